; A SysAdmin network in the style of the IPPC-2008 domain (Guestrin, Koller and Parr's factored
; MDP): computers in a ring, each up or down. A computer that is up fails with probability 0.3
; when the computer upstream of it is down, else with 0.05; a computer that is down comes back
; only when rebooted. Every step pays 1 per computer up (before the step); a reboot costs 1.
; A factored (DBN) domain: each computer's next state depends on itself and its upstream
; neighbour, one `when` part per computer and rule, and each lifted rule (a `forall`) is one
; row of a conditional probability table shared by every computer.
(define (domain sysadmin)
  (:requirements :strips :typing :negative-preconditions :equality :disjunctive-preconditions
                 :existential-preconditions
                 :universal-preconditions :conditional-effects :universal-effects
                 :probabilistic-effects :rewards)
  (:types computer)
  (:predicates (up ?c - computer) (conn ?from ?to - computer))
  (:action reboot
    :parameters (?x - computer)
    :effect (and
      (up ?x)
      (decrease (reward) 1)
      (forall (?c - computer)
        (when (and (up ?c) (not (= ?c ?x)) (exists (?d - computer) (and (conn ?d ?c) (not (up ?d)))))
              (probabilistic 0.3 (not (up ?c)))))
      (forall (?c - computer)
        (when (and (up ?c) (not (= ?c ?x)) (forall (?d - computer) (imply (conn ?d ?c) (up ?d))))
              (probabilistic 0.05 (not (up ?c)))))
      (forall (?c - computer) (when (up ?c) (increase (reward) 1)))))
  (:action wait
    :effect (and
      (forall (?c - computer)
        (when (and (up ?c) (exists (?d - computer) (and (conn ?d ?c) (not (up ?d)))))
              (probabilistic 0.3 (not (up ?c)))))
      (forall (?c - computer)
        (when (and (up ?c) (forall (?d - computer) (imply (conn ?d ?c) (up ?d))))
              (probabilistic 0.05 (not (up ?c)))))
      (forall (?c - computer) (when (up ?c) (increase (reward) 1)))))
)
