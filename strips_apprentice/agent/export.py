"""What an agent learned, written as a domain file that ``solve`` loads.

Preconditions become the learned conjunctions; outcome probabilities the learned distributions.
What is still unknown is marked in comments: a KWIK precondition still in doubt is written as the
literals every surviving hypothesis requires; unknown probabilities as a uniform placeholder.
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction

from strips_apprentice.agent.agents import Agent
from strips_apprentice.errors import ProtocolError
from strips_apprentice.language.requirements import closure
from strips_apprentice.language.writer import write_domain
from strips_apprentice.model import (
    And,
    AndEffect,
    Atom,
    Condition,
    ConditionalEffect,
    Domain,
    Effect,
    Equals,
    Not,
    ProbabilisticEffect,
    RewardEffect,
    UniversalEffect,
)
from strips_apprentice.model.conditions import walk
from strips_apprentice.model.effects import effect_parts, map_effect, walk_effect


def lifted_outcomes(effect: Effect) -> list[tuple[Fraction, Effect]]:
    """The outcomes of a lifted effect, in the order grounding expands them."""
    if isinstance(effect, AndEffect):
        out: list[tuple[Fraction, list[Effect]]] = [(Fraction(1), [])]
        for part in effect.parts:
            out = [(p * q, a + [e]) for p, a in out for q, e in lifted_outcomes(part)]
        return [(p, AndEffect(tuple(_flatten(parts)))) for p, parts in out]
    if isinstance(effect, ProbabilisticEffect):
        result = [(p * q, e) for p, branch in effect.branches for q, e in lifted_outcomes(branch)]
        if effect.leftover > 0:
            result.append((effect.leftover, AndEffect(())))
        return [(p, e) for p, e in result if p > 0]
    if isinstance(effect, ConditionalEffect):
        return [(p, ConditionalEffect(effect.condition, e))
                for p, e in lifted_outcomes(effect.effect)]
    if isinstance(effect, UniversalEffect):
        if any(isinstance(e, ProbabilisticEffect) for e in walk_effect(effect.effect)):
            raise ProtocolError("a probabilistic effect inside forall cannot be written back "
                                "lifted")
        return [(Fraction(1), effect)]
    return [(Fraction(1), effect)]


def _flatten(parts: list[Effect]) -> list[Effect]:
    out: list[Effect] = []
    for part in parts:
        if isinstance(part, AndEffect):
            out.extend(_flatten(list(part.parts)))
        else:
            out.append(part)
    return out


def _literal(agent: Agent, schema: str, index: int) -> Condition:
    feats = agent.features[schema]
    n = feats.n_features
    template = feats.templates[index % n]
    return template if index < n else Not(template)


def _learned_effect(agent: Agent, leaf: Effect, part: int | None, notes: list[str],
                    what: str) -> Effect:
    """``leaf`` (one part of an effect, or a whole effect) with the learned distribution of
    ``part`` over its outcomes; a placeholder, with a note, while it is unknown."""
    outcomes = lifted_outcomes(leaf)
    if len(outcomes) < 2:
        return leaf
    learned = None if part is None else agent.learned_distribution(part)
    if learned is None or len(learned) < len(outcomes):
        learner = agent.outcome_learner
        seen = 0 if part is None or learner is None or agent.settings.granularity == "tabular" \
            else int(learner.counts[part].sum())
        notes.append(f"{what}probabilities unknown ({seen} of {agent.samples} samples): "
                     "uniform placeholder")
        probs = [Fraction(1, len(outcomes))] * len(outcomes)
    else:
        # the learned mass of a virtual "nothing happens" branch is the written leftover
        probs = [Fraction(float(p)).limit_denominator(10**6) for p in learned[:len(outcomes)]]
    return ProbabilisticEffect(tuple(zip(probs, (e for _, e in outcomes), strict=True)))


def learned_domain(agent: Agent) -> tuple[Domain, dict[str, list[str]]]:
    """The domain with the learned preconditions, probabilities and reward amounts, and comments
    per schema."""
    env = agent.env
    domain = env.domain
    parts = env.parts
    part_of = {(int(s), int(lifted)): i for i, (s, lifted) in enumerate(
        zip(parts.part_schema, parts.lifted, strict=True))}
    weights = agent.learned_reward_weights()
    notes: dict[str, list[str]] = {}
    actions = []
    for schema, action in enumerate(domain.actions):
        name = action.name
        notes[name] = []
        precondition = action.precondition
        if agent.learn_preconditions:
            indices, note = agent.precondition_learners[name].written()
            if note:
                notes[name].append(note)
            precondition = And(tuple(_literal(agent, name, i) for i in indices or ()))
        effect = action.effect
        if agent.learn_probabilities and env.factored:
            leaves = {id(leaf): i for i, leaf in enumerate(effect_parts(effect))}

            def learned_leaf(e: Effect, leaves: dict[int, int] = leaves,
                             schema: int = schema, name: str = name) -> Effect | None:
                if id(e) not in leaves:
                    return None
                return _learned_effect(agent, e, part_of.get((schema, leaves[id(e)])),
                                       notes[name], f"part {leaves[id(e)]}: ")
            effect = map_effect(effect, learned_leaf)
        elif agent.learn_probabilities:
            effect = _learned_effect(agent, effect, part_of.get((schema, 0)), notes[name], "")
        if agent.learn_rewards:
            effect = _learned_rewards(effect, name, weights, notes[name])
        actions.append(replace(action, precondition=precondition, effect=effect))
    step = domain.step_reward
    if agent.learn_rewards and "step" in weights:
        step = weights["step"] if weights["step"] is not None else step
        if weights["step"] is None:
            notes.setdefault("step reward", []).append("amount unknown: written as given")
    return replace(domain, actions=tuple(actions), step_reward=step,
                   requirements=_requirements(domain, actions)), notes


def _learned_rewards(effect: Effect, schema: str, weights: dict[str, float | None],
                     notes: list[str]) -> Effect:
    """The effect with each reward term's learned amount (terms numbered in walk order)."""
    terms = {id(e): i for i, e in enumerate(e for e in walk_effect(effect)
                                            if isinstance(e, RewardEffect))}

    def learned(e: Effect) -> Effect | None:
        if not isinstance(e, RewardEffect):
            return None
        amount = weights.get(f"{schema}#{terms[id(e)]}")
        if amount is None:
            notes.append(f"reward term {terms[id(e)]}: amount unknown, written as 0")
            amount = 0.0
        return RewardEffect(round(amount, 9), e.span)
    return map_effect(effect, learned)


def _requirements(domain: Domain, actions: list) -> tuple[str, ...]:  # type: ignore[type-arg]
    """The domain's requirements, plus what the learned preconditions use."""
    declared = closure(domain.requirements)
    needed = []
    for action in actions:
        for cond in walk(action.precondition):
            if isinstance(cond, Equals):
                needed.append(":equality")
            elif isinstance(cond, Not) and isinstance(cond.body, Atom):
                needed.append(":negative-preconditions")
    extra = [r for r in dict.fromkeys(needed) if r not in declared]
    return (*domain.requirements, *extra)


def export_text(agent: Agent) -> str:
    domain, notes = learned_domain(agent)
    s = agent.settings
    header = [f"; learned by strips_apprentice ({s.preconditions} preconditions, {s.outcomes} "
              f"{s.granularity} probabilities, {s.rewards} rewards; hidden: "
              f"{', '.join(agent.env.hidden)}) from {agent.counts.steps} observed steps"]
    for name, lines in notes.items():
        header.extend(f"; {name}: {line}" for line in lines)
    return "\n".join(header) + "\n" + write_domain(domain)
