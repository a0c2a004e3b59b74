"""The closed loop: noise perception, planning with grown footprints, closed-loop retrievals,
the eval journal and its resume, the sweep CLI and the report."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from shelfpick.cli.main import cli
from shelfpick.datasets.generator import generate_scene
from shelfpick.eval.journal import JOURNAL, read_journal
from shelfpick.eval.sweep import Sweep, summarise, table, wilson
from shelfpick.perception.noise import noisy_scene
from shelfpick.planning.inflate import inflated_scene
from shelfpick.planning.model import GraspModel
from shelfpick.scene import PoseSigma
from shelfpick.scene_io import save_scene, scene_from_dict, scene_to_dict
from tests.helpers import box, cfg_with, cup, cyl, make_scene


def run(*args):
    return CliRunner().invoke(cli, list(map(str, args)), catch_exceptions=False)


# -- noise and grown footprints --------------------------------------------------------------


def _noisy(scene, config, seed, xy=0.005, yaw=0.05, size=0.003):
    lay = config.perception.layout
    return noisy_scene(
        scene,
        np.random.default_rng(seed),
        xy=xy,
        yaw=yaw,
        size=size,
        min_size=0.01,
        layout_step=lay.step,
        layout_iterations=lay.max_iterations,
        eps=config.model.geometry_eps,
    )


def test_noise_is_seeded_valid_and_carries_its_sigma(config):
    truth = generate_scene(8, 4, config)
    a, b = _noisy(truth, config, 1), _noisy(truth, config, 1)
    assert a == b
    assert a != _noisy(truth, config, 2)
    scene_from_dict(scene_to_dict(a))  # a valid scene file
    # a box's sides get σ = size, a round object's diameter too (its radius gets size / 2)
    assert all(o.pose_sigma == PoseSigma(0.005, 0.005, 0.05, (0.003, 0.003)) for o in a.objects)
    shifts = [math.hypot(o.x - t.x, o.y - t.y) for o, t in zip(a.objects, truth.objects)]
    assert 0 < np.median(shifts) < 0.02


def test_zero_noise_is_the_truth(config):
    truth = generate_scene(6, 2, config)
    same = _noisy(truth, config, 0, xy=0.0, yaw=0.0, size=0.0)
    for o, t in zip(same.objects, truth.objects):
        assert (o.x, o.y, o.yaw, o.size, o.radius, o.height) == (t.x, t.y, t.yaw, t.size, t.radius, t.height)


def test_a_corridor_that_just_clears_an_obstacle_is_blocked_once_the_obstacle_grows(config):
    # target straight ahead of the robot; an obstacle beside its corridor, 2 mm clear of it
    t = box("t", 0.0, 0.3, 0.05, 0.04)
    m0 = GraspModel(make_scene([t]), config)
    k = int(np.argmin(np.abs(m0.theta)))  # the bin pointing at the robot
    half = float(m0.half_width[0, k])
    o = cyl("o", half + 0.02 + 0.002, 0.15, r=0.02)
    scene = make_scene([t, o.moved(pose_sigma=PoseSigma(0.002, 0.002, 0.0))])
    plain = GraspModel(scene, config)
    grown = GraspModel(scene, config, obstacles=inflated_scene(scene, 2.0, 0.0))
    j = plain.graspable_bins[0].index(k)
    assert plain.grasp_masks[0][j] & 0b10 == 0
    assert grown.grasp_masks[0][j] & 0b10
    # the objects' own grasps are untouched: same reachable bins
    assert plain.graspable_bins == grown.graspable_bins


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.floats(0.0, 4.0))
def test_growing_footprints_never_frees_a_corridor(config, seed, k):
    scene = generate_scene(8, seed, config)
    scene = scene.__class__(
        scene.workspace,
        scene.robot_base,
        scene.target,
        tuple(o.moved(pose_sigma=PoseSigma(0.004, 0.004, 0.05)) for o in scene.objects),
    )
    plain = GraspModel(scene, config)
    grown = GraspModel(scene, config, obstacles=inflated_scene(scene, k, 0.0))
    for q in range(plain.n):
        for a, b in zip(plain.grasp_masks[q], grown.grasp_masks[q]):
            assert a & ~b == 0


# -- the summary (the journal's own tests are in test_journal.py) ------------------------------


def test_summary_counts_unreachable_scenes_apart():
    """Four episodes: two successes, a failure on a scene the arm can reach, one on a scene it
    cannot (flagged), so 2 of 4 overall and 2 of the 3 reachable; a journal row from before
    the flag existed counts as reachable."""

    def row(i, ok, unreachable=None, flag=True):
        r = {
            "algorithm": "robust",
            "n": 8,
            "instance": i,
            "success": ok,
            "cause": None if ok else "x",
            "K": 1,
            "planning_time_s": 0.0,
            "perception_time_s": 0.0,
            "wall_time_s": 1.0,
        }
        if flag:
            r["unreachable"] = unreachable
        return r

    rows = [row(0, True), row(1, True, flag=False), row(2, False), row(3, False, "no IK")]
    (e,) = summarise(rows, [8], ["robust"], 1.96)
    assert e["success_rate"] == 0.5 and e["reachable"] == 3 and e["success_reachable"] == pytest.approx(2 / 3)
    text = table(Sweep(rows, [e], {"n": [8], "algorithms": ["robust"], "confidence": 0.95, "perception": "noise"}))
    assert "robust N=8: 67% of 3" in text


def test_wilson_interval_worked_values():
    lo, hi = wilson(0, 10, 1.959964)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson(10, 10, 1.959964)
    assert lo == pytest.approx(0.7225, abs=1e-4) and hi == pytest.approx(1.0)
    lo, hi = wilson(5, 10, 1.959964)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)


# -- closed loop, end to end ------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_scene(tmp_path_factory):
    scene = make_scene(
        [
            box("target", -0.05, 0.28, 0.07, 0.05, h=0.14),
            cyl("o1", 0.12, 0.1, r=0.03, h=0.12),
            box("o2", -0.06, 0.1, 0.06, 0.05, yaw=0.3, h=0.15),
        ],
        target="target",
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )
    path = tmp_path_factory.mktemp("scene") / "small.json"
    save_scene(scene, path)
    return path


@pytest.mark.parametrize("perception", ["truth", "noise", "sim-camera"])
def test_retrieve_acts_on_what_it_perceives(small_scene, perception):
    r = run("retrieve", small_scene, "--algo", "robust", "--perception", perception, "--json")
    out = json.loads(r.output.strip().splitlines()[-1])
    assert r.exit_code == (0 if out["success"] else 3)
    assert out["steps"], "at least one removal was attempted"
    if perception == "truth":
        assert out["success"], out["cause"]
        assert out["perception_time_s"] == pytest.approx(0.0, abs=0.05)
    if perception == "sim-camera":
        assert out["perception_time_s"] > 0


def test_eval_end_to_end_and_resume_runs_nothing_twice(tmp_path):
    out = tmp_path / "ev"
    args = (
        "eval",
        "--n",
        3,
        "--instances",
        2,
        "--algo",
        "optimal",
        "--perception",
        "truth",
        "--workers",
        2,
        "--out",
        out,
    )
    r = run(*args)
    assert r.exit_code == 0, r.output
    rows = read_journal(out)
    assert sorted(row["key"] for row in rows) == ["n3/i0/optimal/truth", "n3/i1/optimal/truth"]
    before = (out / JOURNAL).read_text()
    r = run(*args)  # same folder without --resume
    assert r.exit_code == 2 and "--resume" in r.output
    r = run(*args, "--resume")
    assert r.exit_code == 0
    assert (out / JOURNAL).read_text() == before  # nothing re-run, nothing lost
    summary = json.loads((out / "results.json").read_text())["summary"]
    assert summary[0]["episodes"] == 2
    assert (out / "success_and_k_vs_n.png").exists()
    r = run("report", out)
    assert r.exit_code == 0
    text = (out / "report.md").read_text()
    assert "success_and_k_vs_n.png" in text and "| algorithm |" in text


def test_ray_and_local_executors_agree(tmp_path):
    pytest.importorskip("ray")
    a = run("eval", "--n", 3, "--instances", 1, "--algo", "optimal", "--perception", "noise", "--out", tmp_path / "a")
    b = run(
        "eval",
        "--n",
        3,
        "--instances",
        1,
        "--algo",
        "optimal",
        "--perception",
        "noise",
        "--executor",
        "ray",
        "--workers",
        1,
        "--out",
        tmp_path / "b",
    )
    assert a.exit_code == b.exit_code == 0

    def strip(rows):
        return [{k: v for k, v in r.items() if not k.endswith("time_s")} for r in rows]

    assert strip(read_journal(tmp_path / "a")) == strip(read_journal(tmp_path / "b"))


def test_bad_arguments_are_clear(tmp_path, small_scene):
    assert run("eval", "--algo", "bogus").exit_code == 2
    r = run("retrieve", small_scene, "--perception", "lidar")
    assert r.exit_code == 2 and "lidar" in r.output
    r = run("report", tmp_path)
    assert r.exit_code == 2 and "not a benchmark" in r.output


def _gate(sigma):
    """Worked by hand: t (r 3 cm) behind a gate of two cylinders (r 2 cm) at x = ±9.5 cm, y = 15 cm.
    The frontal corridor (half-width 7 cm) passes each with 5 mm to spare; grown by 6 mm (2 σ at
    σ = 3 mm) they close every bin of the ±45° sector, grown by 3 mm (1 σ) the frontal bins stay free."""
    s = PoseSigma(sigma, sigma, 0.0)
    return make_scene(
        [
            cyl("t", 0.0, 0.30, r=0.03),
            cyl("a", 0.095, 0.15, r=0.02).moved(pose_sigma=s),
            cyl("b", -0.095, 0.15, r=0.02).moved(pose_sigma=s),
        ],
        x=(-0.3, 0.3),
        y=(0.0, 0.4),
    )


def _too_wide_gate(extent_sigma):
    """Worked by hand: t (r 3 cm) at y = 30 cm behind o (r 3.85 cm) at y = 15 cm, both on the
    axis to the base. t's corridor (half-width 7 cm) at θ off the axis passes o's centre at
    0.15·sin θ, under 7 + 3.85 cm for every θ of the ±45° sector, so o blocks every bin; and o
    is 7.7 cm across, over W_max = 7.5 cm, so it can never be removed."""
    o = cyl("o", 0.0, 0.15, r=0.0385).moved(pose_sigma=PoseSigma(0.0, 0.0, 0.0, (extent_sigma, extent_sigma)))
    return make_scene([cyl("t", 0.0, 0.30, r=0.03), o], x=(-0.3, 0.3), y=(0.0, 0.4))


def _turned_away_cup(yaw_sigma_deg):
    """Worked by hand: t (r 3 cm) at y = 30 cm behind cup o (r 3 cm) at y = 20 cm, both on the
    axis to the base at (0, -0.3). t's corridor (half-width 7 cm) at θ off the axis passes o's
    centre at 0.10·sin θ ≤ 7.1 cm, under 7 + 3 cm, so o blocks every bin. o's free side (yaw + π)
    points at -11.5°; the sector's bins lie in [-135°, -45°], the nearest centre (-45.5°) 34° from
    it, beyond the 30° a cup allows: o can never be grasped. Turned 6° clockwise it could be,
    from the bins centred at -45.5° to -47.5°."""
    o = cup("o", 0.0, 0.20, math.radians(168.5)).moved(pose_sigma=PoseSigma(0.0, 0.0, math.radians(yaw_sigma_deg)))
    return make_scene([cyl("t", 0.0, 0.30, r=0.03), o], x=(-0.3, 0.3), y=(0.0, 0.4))


@pytest.mark.parametrize(
    "worked, option, granted, too_small",
    [
        # 3 mm σ on the diameter: 2 σ narrower it is 7.1 cm, within the stroke; 0.5 mm: 7.6 cm, still too wide
        (_too_wide_gate, "extent_doubt_k", 0.003, 0.0005),
        # 3° σ on the yaw: turned by 2 σ (6°) its free side reaches the sector; 0.5° (1°) is not enough
        (_turned_away_cup, "yaw_doubt_k", 3.0, 0.5),
    ],
    ids=["too-wide", "turned-away"],
)
def test_robust_gives_an_object_the_benefit_of_its_sigma(tmp_path, config, worked, option, granted, too_small):
    from shelfpick.planning.margin_plan import plan_with_margin

    plan, _ = plan_with_margin(worked(granted), config)
    assert plan.valid and plan.sequence == ["o", "t"]
    # the same scene known exactly, or with the fallback off, has no plan
    plan, _ = plan_with_margin(worked(0.0), config)
    assert not plan.valid and plan.status == "infeasible"
    off = cfg_with(tmp_path, pipeline={"robust": {option: 0.0}})
    assert not plan_with_margin(worked(granted), off)[0].valid
    assert not plan_with_margin(worked(too_small), config)[0].valid


def test_extra_reachable_poses_may_only_turn_objects(config):
    # moved objects are refused, not silently mixed in
    from shelfpick.planning.model import GraspModel

    scene = _turned_away_cup(3.0)
    moved = make_scene([cyl("t", 0.0, 0.30, r=0.03), scene.get("o").moved(x=0.01)], x=(-0.3, 0.3), y=(0.0, 0.4))
    with pytest.raises(ValueError, match="same order and places"):
        GraspModel(scene, config, also_reach=[moved])


def test_the_hook_tries_the_directions_the_benefit_of_the_doubt_counts(config):
    # the hook ranks its tries by a model with every footprint grown; that model must reach what
    # the doubt model reaches, or the turned cup's directions would rank behind every plain one
    # and, with the try budget spent on those, never be planned
    from shelfpick.execution.feasibility import roomy_model
    from shelfpick.planning.margin_plan import doubt_model

    model = doubt_model(_turned_away_cup(3.0), config)
    o = model.ids.index("o")
    assert model.graspable_bins[o]  # the turns gave it directions
    roomy = roomy_model(model, config)
    assert (roomy.reach == model.reach).all()
    assert roomy.obstacles is not model.obstacles  # ... and its footprints grew


def test_robust_takes_a_removal_the_way_its_benefit_of_the_doubt_saw(tmp_path):
    # the cup has no free direction in the plain model; the robot must approach it from the
    # directions the turned model found, not give up at execution
    path = tmp_path / "cup.json"
    save_scene(_turned_away_cup(3.0), path)
    r = run("retrieve", path, "--algo", "robust", "--perception", "truth", "--json")
    out = json.loads(r.output.strip().splitlines()[-1])
    assert r.exit_code == 0 and out["success"], out["cause"]
    assert [s["object"] for s in out["steps"]] == ["o", "t"]


@pytest.mark.parametrize(
    "with_margin, without, taken",
    [
        ((None, None), ("a", 1), "bare"),  # no plan with the margin: plan without it
        (("b", 2), ("a", 1), "bare"),  # the margin cost a removal: buy it back
        (("b", 2), ("a", 2), "margin"),  # dropping it saves nothing: keep it
        (("b", 2), (None, None), "margin"),
        (("b", 1), None, "margin"),  # at the model's optimum: never asked again
    ],
)
def test_robust_keeps_the_arm_margin_only_where_it_costs_no_removal(monkeypatch, config, with_margin, without, taken):
    # one blocker in front of the target: the model's optimum on what was seen removes 1
    import types

    import shelfpick.planning.policies as policies
    from shelfpick.planning.plan import PlanResult

    scene = make_scene([cyl("t", 0.0, 0.30, r=0.03), cyl("o", 0.0, 0.20, r=0.035)], x=(-0.3, 0.3), y=(0.0, 0.4))

    class Hooks:
        arm_margin_k = 2.0
        margin = 2.0

        def hook(self):
            return types.SimpleNamespace(motion_time_s=0.0, margin=self.margin)

        def arm_margin(self, on):
            self.margin = self.arm_margin_k if on else 0.0

    asked = []

    def plan(belief, cfg, hook):
        asked.append(hook.margin)
        first, removed = with_margin if hook.margin > 0 else without
        if first is None:
            return PlanResult("optimal", "t", [], False, "failed", reason="no plan"), 0.0
        return PlanResult("optimal", "t", [first] + ["x"] * (removed - 1) + ["t"], True, "ok"), 0.0

    monkeypatch.setattr(policies, "plan_with_margin", plan)
    hooks = Hooks()
    decision = policies.make_policy("robust", config).decide(scene, hooks)
    expected = with_margin if taken == "margin" else without
    assert decision.object == expected[0]
    assert decision.feasibility.margin == (2.0 if taken == "margin" else 0.0)  # checked with the margin taken
    assert hooks.margin == (2.0 if taken == "margin" else 0.0)  # the grasp is planned as checked
    assert asked == ([2.0] if without is None else [2.0, 0.0])


class _BlindFromOneView:
    """A perceiver that sees nothing unless it looks from more views (the target hidden from
    the one tripod), recording each look's `wide`."""

    looks: list[bool] = []

    def __init__(self, mode, config, seed):
        self.mode = mode
        self.time_s = 0.0

    def __call__(self, truth, present, wide=False):
        from shelfpick.errors import PerceptionError

        type(self).looks.append(wide)
        if not wide:
            raise PerceptionError("no detected object has the target colour")
        return truth.current_scene(present)


@pytest.mark.parametrize(
    "algo, max_looks, succeeds, looks",
    [
        ("robust", 3, True, [False, False, True]),  # the offline perception's failure is not robust's
        ("robust", 1, False, [False, False]),  # no second look
        ("global", 3, False, [False]),  # plans once, on the first perception
    ],
)
def test_robust_looks_again_from_more_views_when_it_sees_no_target(
    monkeypatch, tmp_path, algo, max_looks, succeeds, looks
):
    import shelfpick.execution.episode as episode

    monkeypatch.setattr(episode, "Perceiver", _BlindFromOneView)
    monkeypatch.setattr(_BlindFromOneView, "looks", [])
    cfg = cfg_with(tmp_path, pipeline={"robust": {"max_looks": max_looks}})
    r = episode.run_episode(_gate(0.0), algo, cfg, perception="sim-camera", seed=1)
    assert r.success == succeeds and _BlindFromOneView.looks == looks
    if not succeeds:
        assert r.cause == "perception: no detected object has the target colour"


def test_a_wide_look_renders_the_look_again_views(monkeypatch, config):
    import types

    import shelfpick.execution.recording as recording
    import shelfpick.perception.perceive as perceive
    from shelfpick.execution.perceivers import Perceiver

    rendered = []
    monkeypatch.setattr(recording, "look_around", lambda truth, cams, cfg, rng: rendered.append(list(cams)) or [])
    monkeypatch.setattr(perceive, "perceive_views", lambda frames, cfg, photo=None: types.SimpleNamespace(scene=None))
    look = Perceiver("sim-camera", config, 0)
    look(None, [])
    look(None, [], wide=True)
    assert rendered == [list(config.pipeline.cameras), list(config.pipeline.robust.look_again_cameras)]
    assert rendered[0] == ["fixed"] and rendered[1] == ["fixed", "fixed_right"]


def test_robust_buys_a_margin_only_within_the_optimum(tmp_path, config):
    from shelfpick.planning.margin_plan import plan_with_margin

    scene = _gate(0.003)
    plan, level = plan_with_margin(scene, config)
    assert plan.valid and plan.sequence == ["t"] and level == 1.0  # 2 σ would cost a removal
    generous = cfg_with(tmp_path, pipeline={"robust": {"max_extra_removals": 1}})
    plan, level = plan_with_margin(scene, generous)
    assert plan.valid and plan.removed == 1 and level == 2.0
    # with no uncertainty the floor (2 mm) leaves the frontal bins free: the widest level fits
    plan, level = plan_with_margin(_gate(0.0), config)
    assert plan.sequence == ["t"] and level == 2.0
