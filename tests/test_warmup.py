"""``utpp warmup``: the cases it compiles ahead."""

from __future__ import annotations

import re

import numpy as np

from utpp.cli import main
from utpp.kernels.loop import case_block
from utpp.sim import warmup as wu
from utpp.sim.examples import examples
from utpp.sim.experiment import build_experiment


def test_usual_cases_are_the_examples_and_the_paper():
    names = [c.name for c in wu.usual_cases()]
    assert [n for n in names if n.startswith("example ")] == [
        f"example {ex.name}" for ex in examples()
    ]
    assert len([n for n in names if n.startswith("paper ")]) == 6


def test_every_case_is_every_combination_and_each_builds():
    cases = wu.every_case()
    # 3 road kinds x (pp, utpp, its second order, mc-pp, ci-pp, stanley, rear-wheel, lqr,
    # mpc: the registered types but a user's own) x 4 noise models x 2 models
    assert len(cases) == len({c.name for c in cases}) == 3 * 9 * 4 * 2
    assert not any(", python," in c.name for c in cases)
    keys = set()
    for case in cases[::7]:  # a spread of them: each is a valid experiment
        exp = build_experiment(case.config)
        keys.add(type(exp.controller).__name__)
    assert len(keys) >= 4


def test_warmup_command_lists_each_case(monkeypatch, capsys):
    two = wu.usual_cases()[-2:]
    monkeypatch.setattr(wu, "usual_cases", lambda: two)
    assert main(["warmup"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in out[:-1]] == [c.name for c in two]
    assert re.fullmatch(r"2 cases ready in \d+\.\d s", out[-1])


def test_a_case_block_is_made_once_per_process():
    assert case_block(1, 1, False, 0) is case_block(1.0, 1.0, 0.0, 0.0)
    assert case_block(1, 1, False, 0) is not case_block(0, 1, False, 0)


def test_cases_that_differ_in_a_run_time_code_share_a_block():
    """No noise and the paper's noise share a block, and so do the two kinematic models;
    the measurement model, the UKF and each CommonRoad model have blocks of their own."""
    from utpp.kernels.codes import VehicleModel as M

    simple = case_block(1, 0, False, M.PAPER)
    assert all(case_block(1, k, False, m) is simple for k in (0, 1) for m in (M.PAPER, M.EXACT))
    others = [case_block(1, 2, False, M.PAPER), case_block(1, 2, True, M.PAPER)]
    others += [case_block(1, 1, False, m) for m in (M.KS, M.ST, M.STD)]
    assert len({id(b) for b in [simple, *others]}) == 6


def test_a_warmed_up_case_compiles_nothing_more_for_a_run_of_many():
    """The warm-up runs one run of two steps; a user's run of many runs from the same start
    (a broadcast pose, whose copy numpy orders like Fortran) must reuse that compiled block,
    not compile the case a second time for another array layout."""
    from utpp.kernels import loop as kl
    from utpp.sim.config import apply_overrides
    from utpp.sim.simulate import loop_data, simulate

    case = wu.usual_cases()[-1]  # the paper circle's UTPP case
    exp = build_experiment(apply_overrides(case.config, {"simulation.steps": 2}))
    kwargs = exp.simulate_kwargs()
    data = loop_data(
        kwargs["road"], kwargs["controller"], kwargs["vehicle"], kwargs["dt"], kwargs["noise"],
        kwargs.get("actuator"), kwargs.get("estimator"), None, 0,
    )  # fmt: skip
    block = case_block(
        data.ctrl[kl.C_TYPE], data.noise[kl.N_KIND], data.noise[kl.N_UKF] != 0.0,
        data.vehicle[kl.V_MODEL],
    )  # fmt: skip
    compiled = None  # the block's signatures after the one-run warm-up (other tests of this
    # process may have compiled the case on other road kinds before)
    for runs in (1, 3, 40):
        kwargs["runs"] = runs
        simulate(**kwargs, trajectories=runs == 3)
        if compiled is None:
            compiled = list(block.signatures)
        assert block.signatures == compiled, [str(s) for s in block.signatures]
    # nor for a read-only array of per-run start poses
    starts = np.tile(np.asarray(kwargs["start"], dtype=float), (5, 1))
    starts.flags.writeable = False
    simulate(**{**kwargs, "runs": 5, "start": starts}, trajectories=False)
    assert block.signatures == compiled, [str(s) for s in block.signatures]
