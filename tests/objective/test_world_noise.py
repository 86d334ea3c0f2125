"""The world-model noise split: streams, budget keys, bad input, and the statistics."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from vpopt.objective import noise_split as ns
from vpopt.objective.base import RunSpec
from vpopt.objective.budget import KEYED_ALWAYS, get_budget
from vpopt.objective.pipeline import streams, variant_streams


def _state(ss):
    return ss.generate_state(4).tolist()


def test_a_zero_variant_is_the_plain_run():
    plain, same = streams(7), variant_streams(7, vae=0, mdrnn=0)
    assert {k: _state(v) for k, v in plain.items()} == {k: _state(v) for k, v in same.items()}


def test_a_variant_redraws_only_its_part():
    plain, other = streams(7), variant_streams(7, vae=1)
    changed = {k for k in plain if _state(plain[k]) != _state(other[k])}
    assert changed == {"vae"}
    # and never a VAE retry's stream (pipeline._attempt_seed keys retries 1, 2, ...)
    retry = np.random.SeedSequence(plain["vae"].entropy,
                                   spawn_key=(*plain["vae"].spawn_key, 1))
    assert _state(retry) != _state(other["vae"])


@pytest.mark.parametrize("bad,match", [({"data": 1}, "unknown world-model part 'data'"),
                                       ({"vae": -1}, "non-negative integer"),
                                       ({"mdrnn": True}, "non-negative integer")])
def test_bad_variants_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        variant_streams(3, **bad)


def test_a_new_budget_field_keeps_every_committed_key():
    standard = get_budget("standard")
    assert set(standard.to_dict()) == set(KEYED_ALWAYS)
    assert get_budget("standard", vae_kernels="fast").to_dict()["vae_kernels"] == "fast"


@pytest.mark.parametrize("override,match", [
    ({"vae_batch": 5000}, r"budget.vae_batch \(5000\) exceeds the 4200 training frames"),
    ({"mdrnn_batch": 2000}, r"budget.mdrnn_batch \(2000\) exceeds the 1596 training"),
    ({"seq_len": 60}, r"budget.seq_len \(60\) exceeds the scene's 50 frames")])
def test_a_budget_its_data_cannot_fill_is_refused(override, match):
    with pytest.raises(ValueError, match=match):
        RunSpec(budget=get_budget("standard", **override))


def test_the_split_recovers_known_components():
    y = ns.simulate(np.random.default_rng(0), 100_000, 3.0, 4.0, 1.0)
    comp = ns.split_components(y)
    assert comp["var_data"] == pytest.approx(3.0, rel=0.05)
    assert comp["var_vae"] == pytest.approx(4.0, rel=0.05)
    assert comp["var_mdrnn"] == pytest.approx(1.0, rel=0.05)
    assert comp["var_within"] == pytest.approx(8.0, rel=0.03)
    assert sum(comp[f"share_{p}"] for p in ns.PARTS) == pytest.approx(1.0)


def test_split_intervals_cover_at_eight_views():
    rng = np.random.default_rng(5)
    truth, n, hits = (1.0, 6.0, 0.5), 300, dict.fromkeys(ns.PARTS, 0)
    share = dict(zip(ns.PARTS, np.array(truth) / sum(truth), strict=True))
    for _ in range(n):
        ci = ns.split_intervals(ns.simulate(rng, 8, *truth), rng, n_boot=1000)
        for p in ns.PARTS:
            hits[p] += ci[f"share_{p}"][0] <= share[p] <= ci[f"share_{p}"][1]
    # nominal 95% (measured 0.88-0.98); 300 designs: a true 0.90 falls below 0.86 with
    # probability about 1%
    assert all(h / n >= 0.86 for h in hits.values()), hits


def test_the_split_before_s2_recovers_known_components_and_covers():
    y = ns.simulate(np.random.default_rng(1), 100_000, 3.0, 4.0, 1.0)[:, :4]
    comp = ns.split_components(y)
    assert comp["var_data"] == pytest.approx(3.0, rel=0.06)
    assert comp["var_vae"] == pytest.approx(4.0, rel=0.05)
    assert comp["var_within"] == pytest.approx(8.0, rel=0.03)
    rng, truth, n, hits = np.random.default_rng(6), (1.0, 6.0, 0.5), 200, 0
    for _ in range(n):
        ci = ns.split_intervals(ns.simulate(rng, 8, *truth)[:, :4], rng, n_boot=1000)
        hits += ci["share_vae"][0] <= 6.0 / 7.5 <= ci["share_vae"][1]
    assert hits / n >= 0.85, hits  # nominal 95%


def test_the_split_refuses_a_wrong_layout():
    with pytest.raises(ValueError, match=r"\(views, 5\)"):
        ns.split_components(np.zeros((8, 3)))
    with pytest.raises(ValueError, match="finite"):
        ns.split_components(np.full((8, 5), np.nan))


def test_node_labels_name_the_variant():
    assert [ns.node_label(n) for n in ns.NODES] == ["s0", "s0-mdrnn1", "s0-vae1", "s1", "s2"]


def test_the_decision_budget_is_standard_with_another_vae():
    standard, decision = asdict(get_budget("standard")), asdict(get_budget("decision"))
    differ = {k for k, v in decision.items() if standard[k] != v}
    assert differ == {"name", "vae_epochs", "vae_kernels", "probe_min_accuracy",
                      "probe_reference", "vae_attempts"}
    assert (decision["vae_epochs"], decision["vae_kernels"], decision["vae_ramp_epoch"]) == \
        (8, "fast", 0)  # twice standard's epochs, at its batch and learning rate, no ramp
    # a VAE that misses the target is retried, up to 6 trainings: the candidate
    # decision-probe6, whose committed cells priced it (test_world_noise_price.py)
    assert (decision["probe_min_accuracy"], decision["vae_attempts"]) == (0.6, 6)
    # judged against what the frames' pixels show (its third definition, docs/changelog.md)
    assert decision["probe_reference"] == "pixels"
    RunSpec(budget=get_budget("decision"))  # its batches fit its data


@pytest.mark.slow  # three smoke world models, about a minute
def test_variant_world_models_share_what_they_should(tmp_path):
    from golden_digests import stage_digests

    from vpopt.objective import world_rungs
    from vpopt.objective.fidelity import RewardModelRung
    from vpopt.scene.config import SceneConfig
    from vpopt.scene.viewpoint import Viewpoint

    spec = RunSpec(scene=SceneConfig(), budget=get_budget("smoke"), runs_dir=str(tmp_path))
    rung, view = RewardModelRung(), Viewpoint(90, 30)

    def run(variant):
        return world_rungs.evaluate(spec, view, 5, spec.budget, rung.short, rung.name,
                                    rung.version, variant=variant)
    results = {name: run(v) for name, v in (("plain", {}), ("mdrnn", {"mdrnn": 1}),
                                            ("vae", {"vae": 1}))}
    digests = {k: stage_digests(Path(r.run_dir)) for k, r in results.items()}
    assert len({r.run_dir for r in results.values()}) == 3
    assert digests["mdrnn"]["data"] == digests["vae"]["data"] == digests["plain"]["data"]
    assert digests["mdrnn"]["vae"] == digests["plain"]["vae"] != digests["vae"]["vae"]
    assert len({d["mdrnn"] for d in digests.values()}) == 3
    again = run({"mdrnn": 1})  # finished: found, not recomputed
    assert again.cached and again.score == results["mdrnn"].score


CELLS = Path(__file__).resolve().parents[2] / "benchmarks" / "fidelity-results" / "world-noise"


def _scores(cpu: str, budget: str, nodes: list[str]) -> np.ndarray:
    return np.array([[json.loads((CELLS / cpu / budget / f"{v[0]}_{n}.json").read_text())
                      ["score"] for n in nodes] for v in ns.DESIGN_VIEWS])


def test_the_committed_split_is_the_one_the_docs_report():
    y = _scores("amd-epyc", "standard", [ns.node_label(n) for n in ns.NODES])
    comp = ns.split_components(y)
    assert (round(comp["var_data"], 2), round(comp["var_vae"], 2),
            round(comp["var_mdrnn"], 2), round(comp["var_within"], 2)) == (2.55, 0.99, 0.37, 3.92)


def test_the_committed_decision_noprobe_cells_share_standards_rollouts():
    pairs = {b: _scores("amd-epyc", b, ["s0", "s1"]) for b in ("standard", "decision-noprobe")}
    within = {b: float(np.mean(np.var(y, axis=1, ddof=1))) for b, y in pairs.items()}
    assert (round(within["standard"], 2), round(within["decision-noprobe"], 2)) == (3.72, 0.74)
    three = {b: _scores("amd-epyc", b, ["s0", "s1", "s2"])
             for b in ("standard", "decision-noprobe")}
    within = {b: np.var(y, axis=1, ddof=1) for b, y in three.items()}
    means = (within["standard"].mean(), within["decision-noprobe"].mean())
    assert (round(means[0], 2), round(means[1], 2)) == \
        (3.92, 4.27)  # one image-blind decision world model (steep s2) is 3.7 of it
    steep = [v[0] for v in ns.DESIGN_VIEWS].index("steep")
    assert round(within["decision-noprobe"][steep] / len(ns.DESIGN_VIEWS), 1) == 3.7
    for v in ns.DESIGN_VIEWS:  # the same seeds (hence rollouts), another budget
        recs = [json.loads((CELLS / "amd-epyc" / b / f"{v[0]}_s0.json").read_text())
                for b in ("standard", "decision-noprobe")]
        assert recs[0]["seed"] == recs[1]["seed"]
        assert recs[1]["budget"]["vae_epochs"] == 8 and recs[1]["cpu"] == "AMD EPYC"


def test_the_probe_rule_changed_no_committed_score_and_kept_steep_s2s_miss():
    """decision-probe (decision-noprobe + probe_min_accuracy 0.6), AMD EPYC: the 23 world
    models whose first VAE passed both checks are decision-noprobe's to the bit; steep
    s2's three attempts collapsed, missed (0.42) and collapsed, so the rule kept the miss,
    which is the VAE decision-noprobe kept, for 934 CPU s against 412 (docs/fidelity.md)."""
    seeds = ["s0", "s1", "s2"]
    assert (_scores("amd-epyc", "decision-probe", seeds)
            == _scores("amd-epyc", "decision-noprobe", seeds)).all()
    steep = json.loads((CELLS / "amd-epyc" / "decision-probe" / "steep_s2.json").read_text())
    assert (steep["collapses"], steep["probe_misses"]) == (2, 1)
    assert steep["budget"]["probe_min_accuracy"] == 0.6
    others = [json.loads(p.read_text()) for p in (CELLS / "amd-epyc" / "decision-probe")
              .glob("*.json") if p.name != "steep_s2.json"]
    assert len(others) == 23 and all(c["collapses"] + c["probe_misses"] == 0 for c in others)


def test_standard_rerun_in_a_later_session_reproduces_its_committed_cells():
    for v in ns.DESIGN_VIEWS:
        again, first = (json.loads((CELLS / "amd-epyc" / b / f"{v[0]}_s0.json").read_text())
                        for b in ("standard-retimed", "standard"))
        assert again["score"] == first["score"] and again["seed"] == first["seed"]
        assert again["when"] > first["when"]
