; Four computers in a ring, all up; 20 steps.
(define (problem sysadmin-4)
  (:domain sysadmin)
  (:objects c1 c2 c3 c4 - computer)
  (:init (up c1) (up c2) (up c3) (up c4)
         (conn c1 c2) (conn c2 c3) (conn c3 c4) (conn c4 c1))
  (:horizon 20))
