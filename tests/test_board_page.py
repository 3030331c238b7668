"""The boards' figures (sgbench/viz/board_plots.py) and the static leaderboard page
(sgbench/html_board.py, ``sgbench leaderboard --html``), the page opened in headless Chromium."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from sgbench.leaderboard import leaderboard_tables, load_records
from sgbench.records import EpisodeRecord, RecordStore, RunInfo, checkpoint_sha256
from sgbench.viz import board_plots

LEVELS = (1.0, 1.5, 2.0, 2.4, 2.7, 3.0)
# (agent, builder, encoder, seeds, success probability beyond 1.0 m): SRs far apart, so the order is known
ROWS = (("oracle", "-", "-", (0,), 1.0), ("spin", "-", "-", (0,), 0.0),
        ("dagger", "ground-truth", "none", (0, 1), 0.1), ("dagger", "ground-truth", "target", (0, 1), 0.6),
        ("dagger", "ground-truth", "scene", (0, 1), 0.3), ("dagger", "noisy", "target", (0,), 0.45))


def _run(agent, builder, encoder, seed, split, checkpoint=None):
    trained = agent == "dagger"
    return RunInfo(task="pole", task_spec_hash="h", episode_set_hash=f"e-{split}", track="state", builder=builder,
                   builder_options={}, encoder=encoder, encoder_options={}, text_encoder="hashing", agent=agent,
                   agent_options={}, seed=seed, budget=32000 if trained else 0,
                   standard_budget=32000 if trained else 0, code_version="test", protocol_version="2",
                   checkpoint=None if checkpoint is None else str(checkpoint),
                   checkpoint_sha256=None if checkpoint is None else checkpoint_sha256(checkpoint),
                   set_size=10 * len(LEVELS), split=split)


@pytest.fixture(scope="module")
def records(tmp_path_factory) -> Path:
    """A protocol-v2 records folder: six rows of `pole` on 10 test layouts (every start distance), and
    one row on 8 val layouts; the starts at 1.0 m won by everyone (not scored)."""
    root = tmp_path_factory.mktemp("board")
    rng = np.random.default_rng(0)
    for split, layouts, rows in (("test", 10, ROWS), ("val", 10, ROWS[3:4])):
        for agent, builder, encoder, seeds, p in rows:
            for seed in seeds:
                folder = root / "records" / f"{agent}-{builder}-{encoder}-seed{seed}"
                checkpoint = None
                if agent == "dagger":
                    checkpoint = folder / "model.zip"
                    folder.mkdir(parents=True, exist_ok=True)
                    checkpoint.write_bytes(f"{builder}-{encoder}-{seed}".encode())
                run = _run(agent, builder, encoder, seed, split, checkpoint)
                with RecordStore(folder / split / "records.sqlite", "2") as store:
                    store.ensure_run(run)
                    for layout in range(layouts):
                        for level in LEVELS:
                            ok = level == 1.0 or bool(rng.random() < p)
                            store.add(run.run_id, EpisodeRecord(
                                f"pole-{split}-{layout}-{level}", 0, None, level, 0.3, ok, not ok, False, 0.5 * ok,
                                level, level + 0.5, 0.5, 0.1, 80, 0.01, layout=layout))
    return root / "records"


@pytest.fixture(scope="module")
def frame(records):
    return load_records([records])


def _board(frame, split="test"):
    table = leaderboard_tables(frame)[("2", "state", "pole")]
    return table[table["split"] == split].reset_index(drop=True), frame[frame["split"] == split]


def test_a_board_figure_follows_the_style(frame):
    import matplotlib.pyplot as plt

    table, g = _board(frame)
    fig = board_plots.draw_board(table, g, "pole (state track, protocol v2, test split)", "2", "pole")
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    for agent, builder, encoder, _, _ in ROWS[3:]:  # learned rows: the encoder's colour, the builder's style
        line = lines[f"{agent} / {builder} / {encoder}"]
        assert line.get_color() == board_plots.ENCODER_COLOURS[encoder]
        assert line.get_linestyle() == {"ground-truth": "-", "noisy": "--"}[builder]
        assert list(line.get_xdata()) == list(LEVELS)
    floor = [k for k in lines if k.startswith("floor")]
    assert floor == ["floor (best graph-free): dagger / ground-truth / none"]  # spin wins no scored start
    assert lines["oracle (ceiling): oracle / - / -"].get_color() == "black"
    assert "spin / - / -" not in lines and "dagger / ground-truth / none" not in lines  # drawn once, as the floor
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "1.5", "2", "2.4", "2.7", "3"]
    assert ax.get_ylim()[1] > 100 and max(lines["oracle (ceiling): oracle / - / -"].get_ydata()) == 100  # in %
    assert any(t.get_text() == "not\nscored" for t in ax.texts)  # v2: the 1.0 m starts are shaded, not scored
    fig.canvas.draw()
    legend = ax.get_legend().get_window_extent()
    assert legend.x0 > ax.get_window_extent().x1  # the legend is outside the data
    # the band is seed-aware: per distance, the two-way bootstrap of the row's records at that distance
    target = table[table["encoder"] == "target"].iloc[0]
    curve = board_plots.distance_curve(g[g["config_hash"] == target["config_hash"]], target["config_hash"], "test")
    assert (curve["lo"] <= curve["SR"]).all() and (curve["SR"] <= curve["hi"]).all()
    assert curve.set_index("distance").loc[1.0, "SR"] == 1.0 and curve["seeds"].eq(2).all()
    from sgbench.stats import row_seed, seed_aware

    at = g[(g["config_hash"] == target["config_hash"]) & (g["start_distance"] == 2.4)]
    s = seed_aware(at, seed=row_seed(target["config_hash"], "test@2.4"))
    assert list(curve.set_index("distance").loc[2.4, ["SR", "lo", "hi"]]) == pytest.approx([s.SR, s.SR_lo, s.SR_hi])
    plt.close(fig)
    v1 = board_plots.draw_board(table, g, "v1", "1", "pole")
    assert not any("scored" in t.get_text() for t in v1.axes[0].texts)  # v1 counts every start
    plt.close(v1)


def test_the_leaderboard_writes_figures_summary_and_a_self_contained_page(records, tmp_path, capsys):
    from PIL import Image

    from sgbench.cli import main

    out = tmp_path / "board"
    assert main(["leaderboard", str(records), "--no-committed", "--html", "--out", str(out)]) == 0
    for stem in ("pole-state-v2-test", "pole-state-v2-val", "summary-state-v2-test"):
        assert (out / f"{stem}.svg").read_text().lstrip().startswith("<?xml")
        dpi = Image.open(out / f"{stem}.png").info["dpi"]
        assert min(dpi) >= 199
    assert "![summary-state-v2-test](summary-state-v2-test.png)" in (out / "README.md").read_text()
    page = (out / "index.html").read_text()
    # self-contained: nothing fetched from anywhere, every link relative and to a file that is there
    assert not re.search(r"""(src|href)=["'](https?:)?//""", page) and "<link" not in page
    targets = re.findall(r"""(?:src|href)="([^"]+)\"""", page)
    assert targets and all((out / t).exists() for t in targets)
    assert "pole-state-v2-test.png" in targets and "summary-state-v2-test.png" in targets
    assert any(t.endswith("model.zip") for t in targets) and any(t.endswith(".sqlite") for t in targets)
    assert any(t.endswith("baselines/dagger.toml") for t in targets)


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.mark.skipif(not (CHROMIUM and CHROMEDRIVER),
                    reason="Debian's chromium and chromium-driver are not installed (scripts/setup.sh installs them)")
def test_the_page_sorts_in_headless_chromium(frame, tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    from sgbench.html_board import write_html_board

    page = write_html_board(frame, leaderboard_tables(frame), tmp_path / "index.html")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=1400,900",
                 f"--user-data-dir={tmp_path / 'chromium-profile'}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    try:
        driver.get(page.as_uri())
        board = driver.find_element(By.ID, "v2-state-pole-test")
        assert board.is_displayed() and not driver.find_element(By.ID, "v2-state-pole-val").is_displayed()

        def column(name):
            table = board.find_element(By.CSS_SELECTOR, "table.board")
            heads = [th.text for th in table.find_elements(By.CSS_SELECTOR, "thead th")]
            i = heads.index(name)
            return [row.find_elements(By.TAG_NAME, "td")[i].get_attribute("data-sort")
                    for row in table.find_elements(By.CSS_SELECTOR, "tbody tr")]

        def click(name):
            [th] = [th for th in board.find_elements(By.CSS_SELECTOR, "thead th") if th.text.startswith(name)]
            th.click()

        click("encoder")  # text: A to Z first
        assert column("encoder") == sorted(column("encoder"))
        click("SR @ 2 m")  # numbers: highest first, then reversed on a second click
        at2 = [float(v) for v in column("SR @ 2 m")]
        assert at2 == sorted(at2, reverse=True) and at2[0] == 1.0  # the oracle
        click("SR @ 2 m")
        assert [float(v) for v in column("SR @ 2 m")] == sorted(at2)
        click("SR [seed-aware 95%]")
        sr = [float(v) for v in column("SR [seed-aware 95%]")]
        assert sr == sorted(sr, reverse=True) and len(sr) == len(ROWS)
        assert column("agent")[-1] == "spin" and column("encoder")[:2] == ["-", "target"]  # oracle, then target
        driver.save_screenshot(str(tmp_path / "board.png"))
        driver.find_element(By.CSS_SELECTOR, '[data-target="v2-state-pole-val"]').click()  # the split tab
        assert driver.find_element(By.ID, "v2-state-pole-val").is_displayed() and not board.is_displayed()
    finally:
        driver.quit()
    assert (tmp_path / "board.png").stat().st_size > 10_000


def test_a_checkpoint_recorded_on_another_checkout_links_to_this_ones_copy(tmp_path):
    from sgbench.html_board import REPO_ROOT, _existing

    shipped = next((REPO_ROOT / "baselines" / "checkpoints").glob("*/*/model.zip"))
    elsewhere = Path("/elsewhere/checkout") / shipped.relative_to(REPO_ROOT)
    assert _existing(str(elsewhere), [tmp_path]) == REPO_ROOT / shipped.relative_to(REPO_ROOT)
    assert _existing("/elsewhere/checkout/nothing.zip", [tmp_path]) is None
