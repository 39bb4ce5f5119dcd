"""The mission state machine: every transition through one guarded gate."""

import pytest

from services.sequencer.machine import FINAL, STATES, Context, TransitionRefused, transition

READY = Context(
    link="connected",
    armed=True,
    depth_m=9.0,
    altitude_m=0.33,
    has_target=True,
    target_reachable=True,
    holding=False,
)


def test_the_paper_procedure_is_a_path_through_the_machine():
    state = "idle"
    for new, ctx in [
        ("prepare", READY),
        ("descend", READY),
        ("search", READY),
        ("approach", READY),
        ("settle", READY),
        ("pick", READY),
        ("place", Context(**{**READY.__dict__, "holding": True})),
        ("search", READY),
        ("surface", READY),
        ("done", Context(link="connected", armed=False, depth_m=0.1)),
    ]:
        state = transition(state, new, ctx)
    assert state == "done"


@pytest.mark.parametrize(
    "current,new,ctx,reason",
    [
        ("idle", "prepare", Context(link="lost"), "autopilot link is lost"),
        ("prepare", "descend", Context(link="connected", armed=False, depth_m=0.0), "not armed"),
        ("search", "approach", Context(**{**READY.__dict__, "has_target": False}), "no target"),
        ("approach", "settle", Context(**{**READY.__dict__, "altitude_m": None}), "no altitude"),
        (
            "settle",
            "pick",
            Context(**{**READY.__dict__, "altitude_m": 1.5}),
            "outside the pick band",
        ),
        (
            "settle",
            "pick",
            Context(**{**READY.__dict__, "target_reachable": False}),
            "out of the arm's reach",
        ),
        (
            "settle",
            "pick",
            Context(
                **{
                    **READY.__dict__,
                    "manipulator_ok": False,
                    "manipulator_fault": "driver link lost",
                }
            ),
            "driver link lost",
        ),
        ("pick", "place", READY, "holds nothing"),
        ("search", "descend", Context(**{**READY.__dict__, "failsafes": ("leak",)}), "leak"),
        (
            "prepare",
            "descend",
            Context(**{**READY.__dict__, "depth_target_m": 45.0}),
            "beyond the limit",
        ),
        ("surface", "done", Context(link="connected", armed=True, depth_m=5.0), "surface first"),
        ("idle", "pick", READY, "not allowed from idle"),
        (
            "search",
            "place",
            Context(**{**READY.__dict__, "holding": True}),
            "not allowed from search",
        ),
    ],
)
def test_guards_refuse_with_the_reason(current, new, ctx, reason):
    with pytest.raises(TransitionRefused) as err:
        transition(current, new, ctx)
    assert reason in err.value.reason
    assert err.value.current == current and err.value.new == new


@pytest.mark.parametrize("live", sorted(set(STATES) - FINAL))
def test_the_way_to_safety_is_never_guarded(live):
    blocked = Context(link="lost", failsafes=("leak",), manipulator_ok=False)
    for safe in ("surface", "aborted", "failed"):
        assert transition(live, safe, blocked) == safe


@pytest.mark.parametrize("final", sorted(FINAL))
def test_a_final_state_is_final(final):
    for new in STATES:
        with pytest.raises(TransitionRefused, match="has ended"):
            transition(final, new, READY)


def test_pause_resumes_only_where_it_was():
    assert transition("pick", "paused", READY) == "paused"
    assert transition("paused", "pick", READY, resume_to="pick") == "pick"
    with pytest.raises(TransitionRefused, match="resumes to pick"):
        transition("paused", "search", READY, resume_to="pick")


def test_unknown_state():
    with pytest.raises(TransitionRefused, match="unknown state"):
        transition("idle", "fly", READY)
