; A ferry crossing (a small domain of the communications study, issue 21): the goal reward is the
; only reward (no step cost, gamma 1), so a value is the goal reward times the chance of reaching
; the goal within the horizon, and the goal-probability protocol is Algorithm 1's value protocol
; in another unit. Rowing moves one landing on with probability 0.8; the ferry's motor jumps
; two with probability 0.5 and otherwise changes nothing.
(define (domain ferry)
  (:requirements :strips :typing :probabilistic-effects :rewards)
  (:types landing)
  (:predicates (at ?l - landing) (next ?a ?b - landing))
  (:action row
    :parameters (?a ?b - landing)
    :precondition (and (at ?a) (next ?a ?b))
    :effect (probabilistic 0.8 (and (not (at ?a)) (at ?b))))
  (:action motor
    :parameters (?a ?b ?c - landing)
    :precondition (and (at ?a) (next ?a ?b) (next ?b ?c))
    :effect (probabilistic 0.5 (and (not (at ?a)) (at ?c))))
)
