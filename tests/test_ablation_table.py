"""The committed sac-cirl ablation table compiles again, from a clone, out of its committed runs."""

import shutil


def _script():
    from script_loader import load_script

    return load_script("ablate_sac_cirl")


def test_the_committed_ablation_table_is_its_committed_runs_summary(tmp_path, capsys):
    script = _script()
    out = tmp_path / "ablation"
    shutil.copytree(script.PUBLISHED_RUNS, out)  # --summary writes beside the runs: not into the clone
    assert script.main(["--out", str(out), "--summary"]) == 0
    assert (out / "summary.csv").read_text() == script.PUBLISHED.with_suffix(".csv").read_text()
    assert (out / "summary.md").read_text() == script.PUBLISHED.with_suffix(".md").read_text()
    assert "| baseline |" in capsys.readouterr().out


def test_the_val_rule_picks_the_best_faithful_variant_and_never_the_deviation():
    import pandas as pd

    script = _script()
    seeds = [0, 1, 2]

    def frame(scores, done=3):
        return pd.DataFrame([dict(variant=v, val_SR=scores.get(v, 1.0), seeds_done=done) for v in script.VARIANTS])

    assert script.chosen(frame({"literal-rule": 3.0, "stop-zone": 9.0}), seeds) == "literal-rule"
    assert script.chosen(frame({"baseline": 3.0, "authors-start": 3.0}), seeds) == "baseline"  # a tie keeps it
    assert script.chosen(frame({"stop-zone": 9.0}), seeds) == "baseline"
    assert script.chosen(frame({"literal-rule": 3.0}, done=2), seeds) is None  # not every seed finished
