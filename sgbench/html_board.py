"""``sgbench leaderboard --html``: the boards as one static, self-contained web page.

One HTML file, no server, no network: its CSS and script are inline, its figures are the PNG files
:func:`sgbench.leaderboard.write_leaderboard` wrote, linked by relative paths, and so are each row's
records, training config and checkpoints (where the files exist). Tabs select the protocol, then the
task, then the split; every column sorts on a click (numbers as numbers; a second click reverses).

Columns (success rates in %): agent, builder, encoder, SR with its seed-aware 95% interval
(:mod:`sgbench.stats`), SR per start distance (on protocol v2 the distances that are not scored,
:func:`sgbench.protocol.is_scored`, are greyed: they count in no other column), P(> none) with its
interval, the verdict against the floor, seeds, episodes per seed, the training budget, and the
links. The marks are the Markdown boards': † a non-standard budget, ‡ a partial episode set, ◊
records made by code with uncommitted changes, § a one-seed interval.
"""

from __future__ import annotations

import html
import os
from pathlib import Path

import pandas as pd

REPO_ROOT = Path(__file__).resolve().parents[1]

STYLE = """
body { font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 1.5em; color: #222; }
h1 { font-size: 1.4em; margin: 0 0 .3em; } h2 { font-size: 1.15em; margin: 1em 0 .4em; }
.tabs { display: flex; flex-wrap: wrap; gap: .3em; margin: .6em 0 .3em; }
.tabs button { border: 1px solid #bbb; background: #f4f4f4; border-radius: 4px; padding: .25em .8em; cursor: pointer;
  font: inherit; }
.tabs button.active { background: #0072B2; color: #fff; border-color: #0072B2; }
.panel { display: none; } .panel.active { display: block; }
table.board { border-collapse: collapse; margin: .4em 0 1em; font-size: 13px; }
table.board th, table.board td { border-bottom: 1px solid #ddd; padding: .25em .5em; text-align: right;
  white-space: nowrap; }
table.board td.text, table.board th.text { text-align: left; }
table.board th { background: #fafafa; cursor: pointer; user-select: none; position: sticky; top: 0; }
table.board th.sorted-asc::after { content: " \\25B2"; font-size: .75em; }
table.board th.sorted-desc::after { content: " \\25BC"; font-size: .75em; }
table.board .unscored { color: #999; }
table.board tr.partial td { color: #777; }
.interval { color: #666; font-size: .9em; }
.legend, .note { color: #555; font-size: 12.5px; max-width: 60em; }
img.figure { max-width: 100%; height: auto; border: 1px solid #eee; margin: .3em 0; }
a { color: #0060a0; }
"""

SCRIPT = """
document.querySelectorAll('.tabs button').forEach(function (button) {
  button.addEventListener('click', function () {
    var bar = button.parentNode;
    bar.querySelectorAll('button').forEach(function (b) { b.classList.remove('active'); });
    button.classList.add('active');
    var target = document.getElementById(button.dataset.target);
    Array.prototype.forEach.call(target.parentNode.children, function (sibling) {
      if (sibling.classList.contains('panel')) sibling.classList.toggle('active', sibling === target);
    });
  });
});
document.querySelectorAll('table.board').forEach(function (table) {
  table.querySelectorAll('th').forEach(function (th, column) {
    th.addEventListener('click', function () {
      var was = th.classList.contains('sorted-desc') ? 'desc' : th.classList.contains('sorted-asc') ? 'asc' : '';
      var descending = was === '' ? th.dataset.type === 'number' : was === 'asc';  // numbers: highest first
      table.querySelectorAll('th').forEach(function (h) { h.classList.remove('sorted-asc', 'sorted-desc'); });
      th.classList.add(descending ? 'sorted-desc' : 'sorted-asc');
      var body = table.tBodies[0];
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = a.cells[column].dataset.sort, y = b.cells[column].dataset.sort;
        var order;
        if (th.dataset.type === 'number') {
          var fx = x === '' ? NaN : parseFloat(x), fy = y === '' ? NaN : parseFloat(y);
          if (isNaN(fx) && isNaN(fy)) order = 0; else if (isNaN(fx)) return 1; else if (isNaN(fy)) return -1;
          else order = fx - fy;
        } else {
          order = x.localeCompare(y);
        }
        if (order === 0) order = a.dataset.rank - b.dataset.rank;  // ties keep the board's order
        else if (descending) order = -order;
        return order;
      });
      rows.forEach(function (row) { body.appendChild(row); });
    });
  });
});
"""

LEGEND = ("Success rates in %. SR: mean of the per-seed success rates with its seed- and layout-aware 95% "
          "interval (sgbench/stats.py). SR @ R: per start distance R (m); greyed distances are not scored "
          "(protocol v2: a start inside the success distance + 0.25 m). P(&gt; none): the probability that "
          "a training seed of the row beats one of the graph-free none row's, with its interval. vs floor: the "
          "row's interval against the floor's (the best row that sees no graph and no target). † a "
          "non-standard training budget, ‡ a partial episode set (not ranked with full sets), ◊ records made "
          "by code with uncommitted changes, § an interval of one seed (layouts or episodes only). Click a "
          "column's header to sort by it; click again to reverse.")


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _num(v) -> str:
    """A sort key: the number, or '' for none."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return ""
    return "" if f != f else repr(f)


def _pct(v, digits: int = 1) -> str:
    s = _num(v)
    return "" if s == "" else f"{100 * float(v):.{digits}f}"


def _rel(target: Path, page_dir: Path) -> str:
    """``target`` relative to the page's folder, with forward slashes (a link that works from the file)."""
    return Path(os.path.relpath(Path(target).resolve(), page_dir.resolve())).as_posix()


def _existing(path, roots) -> Path | None:
    """``path`` as recorded (relative to one of ``roots``, or absolute: then this checkout's copy of a
    file under ``baselines/`` first, as a checkpoint recorded on another checkout) where that file exists."""
    if path is None or (isinstance(path, float) and path != path) or not str(path):
        return None
    p = Path(str(path))
    candidates = [root / p for root in roots]
    if p.is_absolute():  # recorded on another checkout: this one's copy of a shipped file first
        candidates = [p]
        if "baselines" in p.parts:
            candidates.insert(0, REPO_ROOT.joinpath(*p.parts[p.parts.index("baselines"):]))
    for candidate in candidates:
        if candidate.exists():
            return candidate
    return None


def _row_records(g: pd.DataFrame, row) -> pd.DataFrame:
    """The records behind one board row: its configuration's, and of those the seeds of its coverage
    (a partial row: the seeds that played part of the set; a full row: those that played all of it)."""
    from sgbench.records import PARTIAL_SUFFIX

    config = str(row["config_hash"]).removesuffix(PARTIAL_SUFFIX)
    mine = g[g["config_hash"] == config]
    size = int(row.get("set_size", 0) or 0)
    if size <= 0 or mine.empty:
        return mine
    per_seed = mine.groupby("seed")["episode_id"].transform("nunique")
    return mine[per_seed < size] if bool(row.get("partial", False)) else mine[per_seed >= size]


def _links(records: pd.DataFrame, agent: str, page_dir: Path) -> str:
    roots = [Path.cwd(), REPO_ROOT]
    parts = []
    sources = sorted({str(s) for s in records.get("source", pd.Series(dtype=object)).dropna()})
    files = [f for f in (_existing(s, roots) for s in sources) if f is not None]
    if files:
        parts.append("records " + " ".join(f'<a href="{_e(_rel(f, page_dir))}">{i + 1}</a>'
                                           for i, f in enumerate(files)))
    config = REPO_ROOT / "baselines" / f"{agent.split(' (')[0]}.toml"
    if config.exists():
        parts.append(f'<a href="{_e(_rel(config, page_dir))}">config</a>')
    if "checkpoint" in records:
        checkpoints = []
        for seed, ck in sorted(records.dropna(subset=["checkpoint"]).groupby("seed")["checkpoint"].first().items()):
            found = _existing(ck, roots)
            if found is not None:
                checkpoints.append(f'<a href="{_e(_rel(found, page_dir))}">seed {int(seed)}</a>')
        if checkpoints:
            parts.append("checkpoint " + " ".join(checkpoints))
    return " · ".join(parts)


def _distance_cells(records: pd.DataFrame, levels: list[float]) -> list[tuple[str, str]]:
    rates = records.groupby(records["start_distance"].astype(float).round(6))["success"].mean()
    return [(_pct(rates.get(level)), _num(rates.get(level))) for level in levels]


def board_rows(table: pd.DataFrame, records: pd.DataFrame, page_dir: Path, levels: list[float]) -> list[dict]:
    """One dict per row of one board: its cells as (shown HTML, sort key) pairs, in the board's order."""
    rows = []
    for rank, (_, r) in enumerate(table.iterrows()):
        mine = _row_records(records, r)
        one_seed = " §" if " only (1 seed" in str(r.get("seed_aware_basis", "")) else ""
        sr = (f'{_pct(r["SR"])} <span class="interval">[{_pct(r.get("SR_seed_lo"))}, '
              f'{_pct(r.get("SR_seed_hi"))}]{one_seed}</span>')
        p = r.get("P_gt_none", float("nan"))
        p_cell = "" if _num(p) == "" else (f'{float(p):.2f} <span class="interval">[{float(r["P_gt_none_lo"]):.2f}, '
                                           f'{float(r["P_gt_none_hi"]):.2f}]</span>')
        per_seed = r["episodes"] / max(int(r["seeds"]), 1)
        episodes = f"{per_seed:.0f}" + (f" of {int(r['set_size'])} ‡" if bool(r.get("partial", False)) else "")
        budget = f"{int(r['budget']):,}" + (" †" if bool(r.get("nonstandard_budget", False)) else "")
        agent = str(r["agent"]) + (" ◊" if bool(r.get("uncommitted", False)) else "")
        cells = [(_e(agent), str(r["agent"])), (_e(r["builder"]), str(r["builder"])),
                 (_e(r["encoder"]), str(r["encoder"])), (sr, _num(r["SR"])),
                 *_distance_cells(mine, levels), (p_cell, _num(p)),
                 (_e(r.get("vs_floor", "")), str(r.get("vs_floor", ""))), (str(int(r["seeds"])), _num(r["seeds"])),
                 (episodes, _num(per_seed)), (budget, _num(r["budget"])),
                 (_links(mine, str(r["agent"]), page_dir), "")]
        rows.append(dict(cells=cells, rank=rank, partial=bool(r.get("partial", False))))
    return rows


def _table_html(table: pd.DataFrame, records: pd.DataFrame, page_dir: Path, version: str, task: str) -> str:
    from sgbench.protocol import is_scored, success_distance_of
    from sgbench.sim.episode import DISTANCE_LEVELS

    levels = sorted(set(DISTANCE_LEVELS) | {round(float(d), 6) for d in records["start_distance"]})
    scored = [bool(is_scored(level, success_distance_of(task))) or version != "2" for level in levels]
    header = ([("agent", "text"), ("builder", "text"), ("encoder", "text"), ("SR [seed-aware 95%]", "number")]
              + [(f"SR @ {level:g} m", "number") for level in levels]
              + [("P(&gt; none)", "number"), ("vs floor", "text"), ("seeds", "number"), ("episodes", "number"),
                 ("budget", "number"), ("records · config · checkpoint", "text")])
    ths = []
    for i, (name, kind) in enumerate(header):
        level = i - 4
        unscored = 0 <= level < len(levels) and not scored[level]
        classes = " ".join(c for c in ("text" if kind == "text" else "", "unscored" if unscored else "") if c)
        title = ' title="not scored: the start lies inside the success distance + 0.25 m"' if unscored else ""
        ths.append(f'<th data-type="{kind}"{f" class={chr(34)}{classes}{chr(34)}" if classes else ""}{title}>'
                   f'{name}</th>')
    body = []
    for row in board_rows(table, records, page_dir, levels):
        tds = []
        for i, (shown, key) in enumerate(row["cells"]):
            level = i - 4
            cls = "text" if header[i][1] == "text" else ("unscored" if 0 <= level < len(levels)
                                                          and not scored[level] else "")
            tds.append(f'<td{f" class={chr(34)}{cls}{chr(34)}" if cls else ""} data-sort="{_e(key)}">{shown}</td>')
        partial = ' class="partial"' if row["partial"] else ""
        body.append(f'<tr data-rank="{row["rank"]}"{partial}>' + "".join(tds) + "</tr>")
    return (f'<table class="board"><thead><tr>{"".join(ths)}</tr></thead>\n<tbody>\n' + "\n".join(body)
            + "\n</tbody></table>")


def _figure(figures: dict, name: str, page_dir: Path, alt: str) -> str:
    path = figures.get(name)
    if path is None:
        return ""
    return f'<p><img class="figure" src="{_e(_rel(path, page_dir))}" alt="{_e(alt)}" loading="lazy"></p>'


def _tab_bar(ids_labels: list[tuple[str, str]]) -> str:
    buttons = "".join(f'<button type="button" data-target="{_e(i)}"{" class=" + chr(34) + "active" + chr(34) if k == 0 else ""}>'
                      f'{_e(label)}</button>' for k, (i, label) in enumerate(ids_labels))
    return f'<div class="tabs">{buttons}</div>'


def _panel(panel_id: str, inner: str, active: bool) -> str:
    return f'<div class="panel{" active" if active else ""}" id="{_e(panel_id)}">\n{inner}\n</div>'


def _slug(*parts) -> str:
    return "-".join(str(p).replace(" ", "_") for p in parts if str(p))


def render_html_board(frame: pd.DataFrame, tables: dict, page_dir: str | Path, figures: dict | None = None,
                      title: str = "sgbench leaderboard") -> str:
    """The page's HTML: ``tables`` (:func:`sgbench.leaderboard.leaderboard_tables` of ``frame``, the
    records) by protocol, then task (and track where there are several), then split; ``figures``:
    {file name: path} of the PNG figures to show (board figures ``<stem>.png``, summaries
    ``summary-<track>-v<version>[-test].png``); links are relative to ``page_dir``."""
    from sgbench.stats import split_labels

    page_dir = Path(page_dir)
    figures = figures or {}
    tracks = sorted({track for _, track, _ in tables})
    protocols = sorted({version for version, _, _ in tables})
    proto_panels = []
    for p_i, version in enumerate(protocols):
        keys = sorted(k for k in tables if k[0] == version)
        task_ids = [(_slug("v" + version, track, task), task if len(tracks) == 1 else f"{task} ({track})")
                    for _, track, task in keys]
        task_panels = []
        for t_i, ((_, track, task), (task_id, _)) in enumerate(zip(keys, task_ids)):
            whole = tables[(version, track, task)]
            g_all = frame[(frame["protocol_version"].astype(str) == version) & (frame["track"] == track)
                          & (frame["task"] == task)]
            splits = ([None] if "split" not in whole else
                      sorted(whole["split"].unique(), key=lambda v: (v != "test", v)))
            split_panels = []
            for s_i, split in enumerate(splits):
                table = whole if split is None else whole[whole["split"] == split].reset_index(drop=True)
                g = g_all if split is None else g_all[split_labels(g_all) == split]
                stem = f"{task}-{track}-v{version}" + (f"-{split}" if split else "")
                what = f"{task} ({track} track, protocol v{version}" + (f", {split} split)" if split else ")")
                inner = (f"<h2>{_e(what)}</h2>\n{_table_html(table, g, page_dir, version, task)}\n"
                         + _figure(figures, f"{stem}.png", page_dir, f"success rate against start distance: {what}"))
                split_panels.append((_slug(task_id, split or "all"), split or "all episodes", inner))
            bar = _tab_bar([(i, label) for i, label, _ in split_panels]) if splits != [None] else ""
            task_panels.append(_panel(task_id, bar + "\n".join(_panel(i, inner, k == 0) for k, (i, _, inner)
                                                               in enumerate(split_panels)), t_i == 0))
        summaries = "".join(_figure(figures, name, page_dir, f"protocol v{version} summary")
                            for name in sorted(figures) if name.startswith("summary-") and f"-v{version}" in name)
        inner = (summaries + _tab_bar(task_ids) + "\n".join(task_panels))
        proto_panels.append(_panel(f"v{version}", inner, p_i == 0))
    proto_bar = _tab_bar([(f"v{v}", f"protocol v{v}") for v in protocols])
    body = (proto_bar + "\n".join(proto_panels)) if protocols else "<p>No records yet.</p>"
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{_e(title)}</title>\n"
            f"<style>{STYLE}</style></head>\n<body>\n<h1>{_e(title)}</h1>\n<p class=\"legend\">{LEGEND}</p>\n"
            f"{body}\n<script>{SCRIPT}</script>\n</body></html>\n")


def write_html_board(frame: pd.DataFrame, tables: dict, path: str | Path, figures=None) -> Path:
    """Write the page (:func:`render_html_board`) to ``path`` atomically; ``figures``: paths of the
    figures written beside it (their PNGs are shown)."""
    from sgbench.files import write_atomic as _atomic

    path = Path(path)
    shown = {Path(p).name: Path(p) for p in (figures or []) if Path(p).suffix == ".png"}
    text = render_html_board(frame, tables, path.parent, shown)
    _atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    return path

