; The Wumpus world of section 4.2: the agent at one end of the 5-location chain, the wumpus
; alive at the other; 20 steps.
(define (problem wumpus-5)
  (:domain wumpus)
  (:init (at l1) (wumpus-at l5) (alive))
  (:horizon 20)
)
