; The Wumpus world of Walsh, Hewlett and Morrison (section 4.2) on 5 locations,
; written by `python -m strips_apprentice generate wumpus --size N`. Every action lets
; the wumpus wander while it lives and costs 5 while it lives; the kill probability of
; an arrow has one `when` part per (agent, wumpus) location pair (see
; strips_apprentice.generators.kill_probability).
(define (domain wumpus)
  (:requirements :strips :typing :conditional-effects :probabilistic-effects :rewards)
  (:types location)
  (:constants l1 l2 l3 l4 l5 - location)
  (:predicates (at ?l - location) (wumpus-at ?l - location) (alive))
  ; move one location left (0.9), else stay
  (:action left
    :effect (and
      (when (at l2) (probabilistic 0.9 (and (not (at l2)) (at l1))))
      (when (at l3) (probabilistic 0.9 (and (not (at l3)) (at l2))))
      (when (at l4) (probabilistic 0.9 (and (not (at l4)) (at l3))))
      (when (at l5) (probabilistic 0.9 (and (not (at l5)) (at l4))))
      (when (alive) (decrease (reward) 5))
      (when (and (alive) (wumpus-at l1)) (probabilistic 1/3 (and (not (wumpus-at l1)) (wumpus-at l2))))
      (when (and (alive) (wumpus-at l2)) (probabilistic 1/3 (and (not (wumpus-at l2)) (wumpus-at l1)) 1/3 (and (not (wumpus-at l2)) (wumpus-at l3))))
      (when (and (alive) (wumpus-at l3)) (probabilistic 1/3 (and (not (wumpus-at l3)) (wumpus-at l2)) 1/3 (and (not (wumpus-at l3)) (wumpus-at l4))))
      (when (and (alive) (wumpus-at l4)) (probabilistic 1/3 (and (not (wumpus-at l4)) (wumpus-at l3)) 1/3 (and (not (wumpus-at l4)) (wumpus-at l5))))
      (when (and (alive) (wumpus-at l5)) (probabilistic 1/3 (and (not (wumpus-at l5)) (wumpus-at l4))))
    ))
  ; move one location right (0.9), else stay
  (:action right
    :effect (and
      (when (at l1) (probabilistic 0.9 (and (not (at l1)) (at l2))))
      (when (at l2) (probabilistic 0.9 (and (not (at l2)) (at l3))))
      (when (at l3) (probabilistic 0.9 (and (not (at l3)) (at l4))))
      (when (at l4) (probabilistic 0.9 (and (not (at l4)) (at l5))))
      (when (alive) (decrease (reward) 5))
      (when (and (alive) (wumpus-at l1)) (probabilistic 1/3 (and (not (wumpus-at l1)) (wumpus-at l2))))
      (when (and (alive) (wumpus-at l2)) (probabilistic 1/3 (and (not (wumpus-at l2)) (wumpus-at l1)) 1/3 (and (not (wumpus-at l2)) (wumpus-at l3))))
      (when (and (alive) (wumpus-at l3)) (probabilistic 1/3 (and (not (wumpus-at l3)) (wumpus-at l2)) 1/3 (and (not (wumpus-at l3)) (wumpus-at l4))))
      (when (and (alive) (wumpus-at l4)) (probabilistic 1/3 (and (not (wumpus-at l4)) (wumpus-at l3)) 1/3 (and (not (wumpus-at l4)) (wumpus-at l5))))
      (when (and (alive) (wumpus-at l5)) (probabilistic 1/3 (and (not (wumpus-at l5)) (wumpus-at l4))))
    ))
  ; fire an arrow (unlimited): it may kill the wumpus
  (:action shoot
    :effect (and
      (when (and (alive) (at l1) (wumpus-at l2)) (probabilistic 0.4 (not (alive))))
      (when (and (alive) (at l1) (wumpus-at l3)) (probabilistic 0.2 (not (alive))))
      (when (and (alive) (at l2) (wumpus-at l1)) (probabilistic 0.6 (not (alive))))
      (when (and (alive) (at l2) (wumpus-at l3)) (probabilistic 0.6 (not (alive))))
      (when (and (alive) (at l2) (wumpus-at l4)) (probabilistic 0.3 (not (alive))))
      (when (and (alive) (at l3) (wumpus-at l1)) (probabilistic 0.4 (not (alive))))
      (when (and (alive) (at l3) (wumpus-at l2)) (probabilistic 0.8 (not (alive))))
      (when (and (alive) (at l3) (wumpus-at l4)) (probabilistic 0.8 (not (alive))))
      (when (and (alive) (at l3) (wumpus-at l5)) (probabilistic 0.4 (not (alive))))
      (when (and (alive) (at l4) (wumpus-at l2)) (probabilistic 0.3 (not (alive))))
      (when (and (alive) (at l4) (wumpus-at l3)) (probabilistic 0.6 (not (alive))))
      (when (and (alive) (at l4) (wumpus-at l5)) (probabilistic 0.6 (not (alive))))
      (when (and (alive) (at l5) (wumpus-at l3)) (probabilistic 0.2 (not (alive))))
      (when (and (alive) (at l5) (wumpus-at l4)) (probabilistic 0.4 (not (alive))))
      (when (alive) (decrease (reward) 5))
      (when (and (alive) (wumpus-at l1)) (probabilistic 1/3 (and (not (wumpus-at l1)) (wumpus-at l2))))
      (when (and (alive) (wumpus-at l2)) (probabilistic 1/3 (and (not (wumpus-at l2)) (wumpus-at l1)) 1/3 (and (not (wumpus-at l2)) (wumpus-at l3))))
      (when (and (alive) (wumpus-at l3)) (probabilistic 1/3 (and (not (wumpus-at l3)) (wumpus-at l2)) 1/3 (and (not (wumpus-at l3)) (wumpus-at l4))))
      (when (and (alive) (wumpus-at l4)) (probabilistic 1/3 (and (not (wumpus-at l4)) (wumpus-at l3)) 1/3 (and (not (wumpus-at l4)) (wumpus-at l5))))
      (when (and (alive) (wumpus-at l5)) (probabilistic 1/3 (and (not (wumpus-at l5)) (wumpus-at l4))))
    ))
  ; pick berries (unlimited): +2
  (:action pick
    :effect (and
      (increase (reward) 2)
      (when (alive) (decrease (reward) 5))
      (when (and (alive) (wumpus-at l1)) (probabilistic 1/3 (and (not (wumpus-at l1)) (wumpus-at l2))))
      (when (and (alive) (wumpus-at l2)) (probabilistic 1/3 (and (not (wumpus-at l2)) (wumpus-at l1)) 1/3 (and (not (wumpus-at l2)) (wumpus-at l3))))
      (when (and (alive) (wumpus-at l3)) (probabilistic 1/3 (and (not (wumpus-at l3)) (wumpus-at l2)) 1/3 (and (not (wumpus-at l3)) (wumpus-at l4))))
      (when (and (alive) (wumpus-at l4)) (probabilistic 1/3 (and (not (wumpus-at l4)) (wumpus-at l3)) 1/3 (and (not (wumpus-at l4)) (wumpus-at l5))))
      (when (and (alive) (wumpus-at l5)) (probabilistic 1/3 (and (not (wumpus-at l5)) (wumpus-at l4))))
    ))
)
