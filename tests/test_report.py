"""The sweep report (python -m tamp_ocp.report): jobs grouped by a config key, success averaged across seeds at each
point of training, against numbers worked by hand; the figure and the table written."""

import json

import pytest
from omegaconf import OmegaConf

from tamp_ocp.report import group_curves, main, sweep_jobs


def _job(root, n, part2, seed, points):
    job = root / str(n)
    (job / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"seed": seed, "part2": {"name": part2}}), job / ".hydra" / "config.yaml")
    (job / "progress.json").write_text(json.dumps({"points": [{"elapsed_s": 60.0 * m, "success": s} for m, s in points]}))


def test_the_report_averages_each_variant_over_its_seeds_at_each_point_of_training(tmp_path):
    sweep = tmp_path / "sweep"
    _job(sweep, 0, "none", 0, [(5, 0.2), (10, 0.4)])
    _job(sweep, 1, "none", 1, [(10.2, 0.6), (5.2, 0.4)])  # listed out of order: sorted by time
    _job(sweep, 2, "online", 0, [(5, 0.5), (10, 0.9), (15, 1.0)])  # one point more than its group's other job
    _job(sweep, 3, "online", 1, [(5, 0.7), (10, 0.7)])
    (sweep / "4" / ".hydra").mkdir(parents=True)  # a job without progress.json is left out
    jobs = sweep_jobs(sweep, "part2.name")
    assert [j["group"] for j in jobs] == ["none", "none", "online", "online"]
    curves = group_curves(jobs)
    assert curves["none"]["minutes"] == pytest.approx([5.1, 10.1]) and curves["none"]["success"] == pytest.approx([0.3, 0.5])
    assert curves["none"]["std"] == pytest.approx([0.1, 0.1]) and curves["none"]["jobs"] == 2
    assert curves["online"]["success"] == pytest.approx([0.6, 0.8]) and len(curves["online"]["minutes"]) == 2
    assert main([str(sweep), "--by", "part2.name", "--out", str(tmp_path / "fig" / "fig18")]) == 0
    for suffix in (".png", ".svg", ".json", ".md"):
        assert (tmp_path / "fig" / f"fig18{suffix}").stat().st_size > 0
    assert "| online | 2 | 10.0 | 80.0 ± 10.0 % |" in (tmp_path / "fig" / "fig18.md").read_text()
    with pytest.raises(SystemExit, match="no key feedback.name"):
        sweep_jobs(sweep, "feedback.name")
