"""`handctl report LOG --out DIR`: what a session achieved, as Markdown and a PNG.

The summary (``report.md``, also printed) gives reps completed vs planned per block and set, the
achieved ROM per joint per set (from feedback) against the planned range, every load reversal,
pauses, faults, and the time under motion. The figure (``report.png``, matplotlib from the
``[plot]`` extra, imported only here) shows the ROM per set for each finger's joints and the load of
the exercised servos over session time with the reversals marked.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from controller.errors import UserError
from controller.extras import missing_extra
from controller.names import CHANNELS, FINGERS, joints_of
from controller.rehab.events import EventKind, Fault, Resume, Reversal, SessionEnd, SessionStart, Trace
from controller.rehab.log import LogContents

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FINGER_COLOURS = {"thumb": "#8c564b", "index": "#1f77b4", "middle": "#2ca02c", "ring": "#d62728", "little": "#9467bd"}
JOINT_SHADES = {0: 1.0, 1: 0.72, 2: 0.45}   # proximal darkest


@dataclass
class SetSummary:
    block: int
    block_name: str
    set: int
    planned: int
    completed: int = 0
    attempted: int = 0
    reversals: int = 0
    achieved: dict[str, list[float]] = field(default_factory=dict)   # joint -> max flexion per completed rep
    achieved_lo: dict[str, list[float]] = field(default_factory=dict)
    target: dict[str, tuple[float, float]] = field(default_factory=dict)


@dataclass
class Summary:
    log: LogContents
    start: SessionStart
    sets: list[SetSummary]
    reversals: list[Reversal]
    faults: list[Fault]
    pauses: int
    paused_s: float
    motion_s: float
    hold_s: float
    rest_s: float
    session_s: float
    end_reason: str
    runs: int
    planned_reps: int
    completed_reps: int

    @property
    def joints(self) -> list[str]:
        seen = {j for s in self.sets for j in s.achieved} | {j for s in self.sets for j in s.target}
        return [c for c in CHANNELS if c in seen]


def summarize(log: LogContents) -> Summary:
    start = log.start
    sets: OrderedDict[tuple[int, int], SetSummary] = OrderedDict()
    for b in start.get("blocks", []):
        for i, n in enumerate(b.get("reps_per_set", [])):
            sets[(b["index"], i + 1)] = SetSummary(b["index"], b["name"], i + 1, int(n))
    motion = hold = rest = 0.0
    for rep in log.reps:
        key = (rep["block"], rep["set"])
        s = sets.setdefault(key, SetSummary(rep["block"], rep["block_name"], rep["set"], 0))
        s.attempted += 1
        s.reversals += int(rep.get("reversals", 0))
        motion += float(rep.get("motion_s", 0.0))
        hold += float(rep.get("hold_s", 0.0))
        rest += float(rep.get("rest_s", 0.0))
        for joint, (lo, hi) in rep.get("target_deg", {}).items():
            old = s.target.get(joint)
            s.target[joint] = (lo, hi) if old is None else (min(old[0], lo), max(old[1], hi))
        if rep.get("completed"):
            s.completed += 1
            for joint, (lo, hi) in rep.get("rom_deg", {}).items():
                s.achieved.setdefault(joint, []).append(hi)
                s.achieved_lo.setdefault(joint, []).append(lo)
    ends = log.of(EventKind.SESSION_END, SessionEnd)
    end_reason = ends[-1]["reason"] if ends else "killed (no end recorded)"
    session_s = 0.0
    for e in log.events:
        for k in ("session_s", "t_end"):
            v = e.get(k)
            if isinstance(v, (int, float)):
                session_s = max(session_s, float(v))
    resumes = log.of(EventKind.RESUME, Resume)
    return Summary(
        log=log, start=start, sets=list(sets.values()), reversals=log.of(EventKind.REVERSAL, Reversal),
        faults=log.of(EventKind.FAULT, Fault),
        pauses=log.count(EventKind.PAUSE), paused_s=sum(float(e.get("paused_s", 0.0)) for e in resumes),
        motion_s=motion, hold_s=hold, rest_s=rest, session_s=session_s, end_reason=end_reason,
        runs=log.count(EventKind.SESSION_START) + log.count(EventKind.SESSION_RESUME),
        planned_reps=int(start.get("planned_reps", 0)),
        completed_reps=sum(1 for r in log.reps if r.get("completed")),
    )


def _mmss(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 60}:{s % 60:02d}"


def markdown(summary: Summary, png_name: str | None = "report.png") -> str:
    """The report's Markdown: the header facts, then one section per table, then the stops and notes."""
    lines = _md_header(summary)
    if png_name:
        lines += [f"![ROM per set and load over time]({png_name})", ""]
    lines += ["## Reps per set", "", "| block | set | planned | completed | reversals |", "|---|---:|---:|---:|---:|"]
    for s in summary.sets:
        lines.append(f"| {s.block + 1} {s.block_name} | {s.set} | {s.planned} | {s.completed} | {s.reversals} |")
    lines.append("")
    lines += _md_rom(summary) + _md_reversals(summary)
    if summary.faults:
        lines += ["## Faults", ""]
        for f in summary.faults:
            lines.append(f"- {_mmss(f.get('session_s', 0))}: servo {f.get('servo')}: {', '.join(f.get('errors', []))}")
        lines.append("")
    ends = summary.log.of(EventKind.SESSION_END, SessionEnd)
    details = [e["detail"] for e in ends if e.get("detail")]
    if details:
        lines += ["## Stops", ""] + [f"- {d}" for d in details] + [""]
    notices = summary.start.get("notices") or []
    if notices:
        lines += ["## Limits applied (from the plan)", ""] + [f"- {n}" for n in notices] + [""]
    for note in summary.log.notes:
        lines.append(f"_Note: {note}_")
    return "\n".join(lines).rstrip() + "\n"


def _md_header(summary: Summary) -> list[str]:
    """The title and the session's facts: files, runs, ending, reps, time, reversals."""
    st = summary.start
    return [
        f"# Session report: {st.get('script_name', '?')} — {st.get('patient', '?')}", "",
        f"- Script: `{st.get('script')}` (sha256 {str(st.get('script_sha256'))[:12]}…)",
        f"- Profile: `{st.get('profile')}` (sha256 {str(st.get('profile_sha256'))[:12]}…)",
        f"- Hand: `{st.get('hand')}`; bus: {st.get('bus', '?')}",
        f"- Started {st.get('started', '?')}; {summary.runs} run(s)"
        + (f" (resumed {summary.runs - 1}×)" if summary.runs > 1 else "")
        + (f"; speed x{st.get('speed_factor')}" if st.get("speed_factor", 1) != 1 else ""),
        f"- Ended: **{summary.end_reason}**",
        f"- Reps completed: **{summary.completed_reps} of {summary.planned_reps}** planned",
        f"- Time: session {_mmss(summary.session_s)}, under motion {_mmss(summary.motion_s)}, holding "
        f"{_mmss(summary.hold_s)}, resting {_mmss(summary.rest_s)}; {summary.pauses} pause(s)"
        + (f" ({_mmss(summary.paused_s)})" if summary.paused_s else ""),
        f"- Load reversals: **{len(summary.reversals)}**; faults: {len(summary.faults)}",
        "",
    ]


def _md_rom(summary: Summary) -> list[str]:
    """One table per block: per joint and set, the mean maximum flexion reached / the planned maximum."""
    lines = ["## Achieved ROM per joint per set", "",
             "Maximum flexion reached (mean over the set's completed reps, from feedback) / the planned "
             "maximum, in degrees; the plot shows the whole range reached.", ""]
    blocks: OrderedDict[int, list[SetSummary]] = OrderedDict()
    for s in summary.sets:
        blocks.setdefault(s.block, []).append(s)
    for block, sets in blocks.items():
        joints = [c for c in CHANNELS if any(c in s.target or c in s.achieved for s in sets)]
        if not joints:
            continue
        lines.append(f"### Block {block + 1}: {sets[0].block_name}")
        lines.append("")
        lines.append("| joint | " + " | ".join(f"set {s.set}" for s in sets) + " |")
        lines.append("|---|" + "---:|" * len(sets))
        for joint in joints:
            lines.append(f"| {joint} | " + " | ".join(_md_rom_cell(s, joint) for s in sets) + " |")
        lines.append("")
    return lines


def _md_rom_cell(s: SetSummary, joint: str) -> str:
    got = s.achieved.get(joint)
    want = s.target.get(joint)
    a = f"{sum(got) / len(got):.1f}" if got else "—"
    b = f"{want[1]:.1f}" if want else "—"
    return f"{a} / {b}"


def _md_reversals(summary: Summary) -> list[str]:
    """The load reversals table (nothing when there were none)."""
    if not summary.reversals:
        return []
    lines = ["## Load reversals", "", "| time | block | set | rep | joint | angle ° | load | threshold | in a row |",
             "|---:|---|---:|---:|---|---:|---:|---:|---:|"]
    for e in summary.reversals:
        lines.append(f"| {_mmss(e.get('session_s', 0))} | {e.get('block_name')} | {e.get('set')} | {e.get('rep')} | "
                     f"{e.get('joint')} | {e.get('angle_deg')} | {e.get('load')} | {e.get('threshold')} | "
                     f"{e.get('in_a_row')} |")
    lines.append("")
    return lines


def _colour(channel: str) -> Any:
    from matplotlib.colors import to_rgb

    finger, joint = channel.split(".")
    base = to_rgb(FINGER_COLOURS[finger])
    shade = JOINT_SHADES[joints_of(finger).index(joint)]
    return tuple(1 - (1 - c) * shade for c in base)


def _mean(values: list[float] | None) -> float:
    return sum(values) / len(values) if values else float("nan")


def _grey(i: int) -> tuple[float, float, float]:
    """The legend's shade of a finger's i-th joint (proximal 0), in grey: the key for every finger's colour."""
    level = 1 - (1 - 0.35) * JOINT_SHADES[i]
    return (level, level, level)


def plot(summary: Summary, path: str | Path | IO[bytes]) -> None:
    """Write the report figure (PNG) to a path or a binary file."""
    try:
        import matplotlib
    except ImportError:
        raise missing_extra("the report plot", "matplotlib", "plot") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.gridspec import GridSpec

    joints = summary.joints
    fingers = [f for f in FINGERS if any(j.startswith(f + ".") for j in joints)] or ["index"]
    fig = plt.figure(figsize=(12, 7.5), dpi=110)
    grid = GridSpec(2, len(fingers), figure=fig, height_ratios=[1.0, 1.1], hspace=0.45, wspace=0.25)
    for k, finger in enumerate(fingers):
        _rom_panel(fig.add_subplot(grid[0, k]), summary, finger, first=k == 0)
    _joint_legend(fig)
    _load_panel(fig.add_subplot(grid[1, :]), summary)
    st = summary.start
    fig.suptitle(f"{st.get('script_name', '')} — {st.get('patient', '')}: {summary.completed_reps}/"
                 f"{summary.planned_reps} reps, {len(summary.reversals)} reversals, ended {summary.end_reason}",
                 fontsize=11)
    fig.savefig(path, bbox_inches="tight", format="png")
    plt.close(fig)


def _rom_panel(ax: Axes, summary: Summary, finger: str, first: bool) -> None:
    """One finger's ROM per set: a bar per joint from the mean lowest to the mean highest angle reached,
    with the planned range's ends as black ticks."""
    x = list(range(len(summary.sets)))
    names = [f"{finger}.{j}" for j in joints_of(finger) if f"{finger}.{j}" in summary.joints]
    width = 0.8 / max(1, len(names))
    for n, joint in enumerate(names):
        xs = [i + (n - (len(names) - 1) / 2) * width for i in x]
        top = [_mean(s.achieved.get(joint)) for s in summary.sets]
        bottom = [_mean(s.achieved_lo.get(joint)) for s in summary.sets]
        ax.bar(xs, [t - b for t, b in zip(top, bottom, strict=False)], bottom=bottom, width=width * 0.92,
               color=_colour(joint))
        for side in (1, 0):
            want = [s.target[joint][side] if joint in s.target else float("nan") for s in summary.sets]
            ax.scatter(xs, want, marker="_", s=110, color="black", linewidths=1.2, zorder=3)
    ax.set_title(finger, fontsize=10, color=FINGER_COLOURS[finger], fontweight="bold")
    ax.set_xticks(x)
    ax.set_xticklabels([f"{s.block + 1}.{s.set}" for s in summary.sets], fontsize=8)
    ax.set_xlabel("block.set", fontsize=8)
    if first:
        ax.set_ylabel("ROM reached per set (°)", fontsize=9)
    ax.tick_params(axis="y", labelsize=8)
    low = min([0.0] + [s.target[j][0] for s in summary.sets for j in names if j in s.target])
    high = max([10.0] + [s.target[j][1] for s in summary.sets for j in names if j in s.target])
    ax.set_ylim(low - 2.0, high * 1.12)
    ax.grid(axis="y", alpha=0.3)


def _joint_legend(fig: Figure) -> None:
    """The key between the rows: the joint shades (in grey) and the planned-range ticks."""
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    keys: list[Artist] = [Patch(color=_grey(i), label=label)
                          for i, label in enumerate(("mcp (thumb: cmc)", "pip (thumb: mcp)", "dip (thumb: ip)"))]
    keys.append(Line2D([], [], color="black", marker="_", ls="none", markersize=12, label="planned range (min, max)"))
    fig.legend(handles=keys, loc="center", bbox_to_anchor=(0.5, 0.505), ncol=4, fontsize=8, frameon=False)


def _load_traces(summary: Summary) -> dict[str, tuple[list[float], list[float]]]:
    """(session times, loads) per joint from the log's traces, with a gap (nan) between reps."""
    traces: dict[str, tuple[list[float], list[float]]] = {}
    last_rep: dict[str, object] = {}
    for tr in summary.log.of(EventKind.TRACE, Trace):
        ts = tr.get("t") or []
        for joint, values in (tr.get("load") or {}).items():
            xs, ys = traces.setdefault(joint, ([], []))
            if joint in last_rep and last_rep[joint] != tr.get("rep_index"):
                xs.append(float("nan"))   # break the line between reps
                ys.append(float("nan"))
            last_rep[joint] = tr.get("rep_index")
            for t, v in zip(ts, values, strict=False):
                if t is not None and v is not None:
                    xs.append(t)
                    ys.append(v)
    return traces


def _load_panel(ax: Axes, summary: Summary) -> None:
    """The load of the exercised servos over session time, with thresholds, reversals and block starts."""
    traces = _load_traces(summary)
    for joint in [c for c in CHANNELS if c in traces]:
        xs, ys = traces[joint]
        ax.plot(xs, ys, color=_colour(joint), lw=1.1, label=joint)
    thresholds = summary.start.get("thresholds") or {}
    servos = summary.start.get("servos") or {}
    shown = sorted({float(v) for sid, v in thresholds.items() if v is not None and servos.get(sid) in traces})
    for value in shown:
        ax.axhline(value, color="0.35", ls="--", lw=0.9)
        ax.annotate(f"reversal threshold {value:g}", (0.995, value), xycoords=("axes fraction", "data"),
                    ha="right", va="bottom", fontsize=7, color="0.3")
    for e in summary.reversals:
        ax.scatter([e.get("session_s", 0)], [e.get("load", 0)], marker="v", s=60, color="red", zorder=4,
                   edgecolors="black", linewidths=0.5)
    _mark_block_starts(ax, summary)
    if summary.reversals:
        ax.scatter([], [], marker="v", s=60, color="red", edgecolors="black", linewidths=0.5, label="reversal")
    ax.set_title("load of the exercised servos over the session", fontsize=10)
    ax.set_xlabel("session time (s, pauses excluded)", fontsize=9)
    ax.set_ylabel("|load| (fraction of rated torque)", fontsize=9)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=8)
    if traces:
        ax.legend(fontsize=7, ncol=min(8, len(traces) + 1), loc="upper left", bbox_to_anchor=(0, -0.16),
                  frameon=False)


def _mark_block_starts(ax: Axes, summary: Summary) -> None:
    """A faint vertical line, labelled with the block, where each block's first rep began."""
    block_starts: dict[int, float] = {}
    for rep in summary.log.reps:
        block_starts.setdefault(rep["block"], float(rep["t_start"]))
    for block, t0 in sorted(block_starts.items(), key=lambda kv: kv[1]):
        ax.axvline(t0, color="0.8", lw=0.8, zorder=0)
        name = next((s.block_name for s in summary.sets if s.block == block), str(block))
        ax.annotate(f"{block + 1} {name}", (t0, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                    xytext=(3, -10), textcoords="offset points", color="0.35")


def write_report(log: LogContents, out_dir: str | Path, with_plot: bool = True,
                 force: bool = False) -> tuple[str, Path, Path | None]:
    """Write report.md (and report.png) into ``out_dir``; existing ones are refused without ``force``."""
    from controller.formats.safe_write import AtomicFile, Overwrite, check_destination, write_text

    folder = Path(out_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"--out: cannot create {folder}: {err.strerror}") from None
    md = folder / "report.md"
    png = folder / "report.png" if with_plot else None
    for path in (md, png):
        if path is not None:
            check_destination(path, Overwrite.REFUSE, force, "--out")
    summary = summarize(log)
    if png is not None:
        with AtomicFile(png, Overwrite.REFUSE, force, "--out", binary=True) as out:
            plot(summary, out.binary)
    text = markdown(summary, png.name if png is not None else None)
    write_text(md, text, Overwrite.REFUSE, force, "--out")
    return text, md, png
