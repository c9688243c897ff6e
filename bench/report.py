#!/usr/bin/env python
"""One command for the whole benchmark report: runs the bench scripts, writes REPORT.md.

    python bench/report.py            # --full: every script with its defaults and --write;
                                      # REPORT.md next to their results in bench/results/
    python bench/report.py --quick    # smallest settings (< 2 min on 2 cores), a smoke test;
                                      # nothing committed is overwritten: REPORT.md goes to
                                      # bench/results/quick/ (git-ignored)
    python bench/report.py --out DIR  # REPORT.md (and bench_accuracy's files) in DIR
    sospnp bench [--quick|--full] [--out DIR] [--repo DIR]   # the same, from the CLI

Each step is one script run as a subprocess of this Python (``sys.executable``) from the
repository root, its stdout captured. Every script in bench/ is a step (bench_*.py and
sdpa_formulation.py's self-test), then ``sospnp demo --plot``; not run: ``NOT_STEPS`` below
(common.py, report.py, check_identical.py: not benchmarks). Quick mode does not pass
``--write`` to the scripts that can only write into bench/results/ (their tables are taken from
stdout into the report); full mode does, except for ``STDOUT_ONLY``, and the report links the
files each step wrote. A step that fails is recorded as
failed, with the tail of its stderr, and the command exits with 1 at the end. A script that is
not there (bench_accuracy.py in older checkouts) is recorded as skipped.

REPORT.md holds the date (UTC), the command, the machine (platform, CPU model, cores, memory),
package versions, one section per step (its markdown tables, a link to its results file, the
full output folded) and the PNGs of the output folder, embedded with relative links.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402

HERE, ROOT, RESULTS = common.HERE, common.ROOT, common.RESULTS

# (distribution names tried in order, label); import names differ: cv2, sdpap
PACKAGES = [
    (("sospnp",), "sospnp"),
    (("numpy",), "numpy"),
    (("scipy",), "scipy"),
    (
        (
            "opencv-python-headless",
            "opencv-python",
            "opencv-contrib-python-headless",
            "opencv-contrib-python",
        ),
        "opencv",
    ),
    (("poselib",), "poselib"),
    (("sdpa-python",), "sdpa-python (sdpap)"),
    (("cvxpy",), "cvxpy"),
    (("matplotlib",), "matplotlib"),
    (("tqdm",), "tqdm"),
]


@dataclass
class Step:
    """One benchmark run: ``script`` (a path, or None for a ``python -m`` command) and args."""

    name: str
    title: str
    script: Path | None
    args: list[str]
    module: str | None = None  # run ``python -m module args`` instead of a script
    markdown: bool = True  # stdout is markdown (tables, headings); else shown as plain text
    outputs: tuple = ()  # glob patterns of the files it may write (empty: any file)

    def command(self) -> list[str]:
        if self.module is not None:
            return [sys.executable, "-m", self.module, *self.args]
        return [sys.executable, str(self.script), *self.args]

    def display(self, root: Path = ROOT) -> str:
        """The command as a reader would type it from the repository root."""
        if self.module is not None:
            head = ["python", "-m", self.module]
        else:
            try:
                head = ["python", str(Path(self.script).resolve().relative_to(root))]
            except ValueError:
                head = ["python", str(self.script)]

        def short(a):
            if os.path.isabs(a):
                try:
                    return Path(a).resolve().relative_to(Path(root).resolve()).as_posix()
                except ValueError:
                    pass
            return a

        return " ".join(shlex.quote(short(a)) for a in [*head, *self.args])


@dataclass
class StepResult:
    step: Step
    status: str  # "ok", "failed" or "skipped"
    seconds: float = 0.0
    stdout: str = ""
    stderr_tail: str = ""
    returncode: int | None = None
    written: list[Path] = field(default_factory=list)  # files the step created or changed


# Every script in bench/ is a step of the report except these (checked by
# tests/python/test_report_and_plot.py): they are not benchmarks.
NOT_STEPS = {
    "common.py": "the shared module every script imports",
    "report.py": "this command",
    "ab_compare.py": "a before/after timing: it needs a second installation (--python-b)",
    "check_identical.py": "a before/after bit-identity check: it needs results stored with the "
    "build before a change (--write FILE), then --compare FILE",
}
# Full-mode steps that print their tables without --write (their committed files also hold a
# comparison with an older build, made by the command written in them), or write nothing.
STDOUT_ONLY = {"undistort", "overhead", "sdpa_formulation", "dropin", "wedges", "simd"}


def build_steps(quick: bool, out: Path, bench_dir: Path = HERE) -> list[Step]:
    """The report's steps: smallest settings for --quick, defaults plus --write otherwise."""
    b = Path(bench_dir)
    # the steps run from the repository root: a folder inside it is passed relative, so that
    # the commands the scripts record in their results name no machine's absolute path
    if Path(out).resolve().is_relative_to(ROOT.resolve()):
        out = Path(out).resolve().relative_to(ROOT.resolve())
    if quick:
        spec = [
            ("core", "Core timing (bench_core.py)", "bench_core.py", ["--quick"]),
            (
                "formulations",
                "Algorithm 1: image vs moment form (bench_formulations.py)",
                "bench_formulations.py",
                ["--instances", "5"],
            ),
            (
                "paper",
                "The paper's comparison: Alg. 1 vs NPnP (bench_paper.py)",
                "bench_paper.py",
                ["--quick"],
            ),
            (
                "slices",
                "Algorithm 2, slices: Table 1 and timings (bench_slices.py)",
                "bench_slices.py",
                ["--quick", "--no-cpp"],
            ),
            (
                "batch",
                "Batch throughput and memory (bench_batch.py)",
                "bench_batch.py",
                ["--quick"],
            ),
            (
                "robust",
                "Robust pose: LO-RANSAC vs OpenCV vs poselib (bench_robust.py)",
                "bench_robust.py",
                ["--trials", "2", "--n", "100"],
            ),
            (
                "accuracy",
                "Accuracy (bench_accuracy.py)",
                "bench_accuracy.py",
                ["--quick", "--write", "--out", str(out)],
            ),
            (
                "real",
                "Realistic inputs: pixels and camera models (bench_real.py)",
                "bench_real.py",
                ["--quick"],
            ),
            (
                "undistort",
                "Undistortion per camera model (bench_undistort.py)",
                "bench_undistort.py",
                ["--n", "10", "1000", "--repeats", "3"],
            ),
            (
                "simd",
                "The SIMD copies of the per-point kernels (bench_simd.py)",
                "bench_simd.py",
                ["--n", "2000", "--repeats", "3"],
            ),
            (
                "overhead",
                "The Python call's overhead (bench_overhead.py)",
                "bench_overhead.py",
                ["--quick"],
            ),
            (
                "generalized",
                "Multi-camera rigs (bench_generalized.py)",
                "bench_generalized.py",
                [
                    "--rigs",
                    "20",
                    "--ransac-trials",
                    "2",
                    "--scenes",
                    "2",
                    "--ns",
                    "10,100",
                    "--extra-ns",
                    "",
                ],
            ),
            (
                "nontight",
                "Proofs beyond Algorithm 1 on the non-tight fixtures (bench_nontight.py)",
                "bench_nontight.py",
                ["--repeats", "1"],
            ),
            (
                "pnpl",
                "Points and lines (bench_pnpl.py)",
                "bench_pnpl.py",
                ["--scenes", "5", "--repeats", "3", "--timed", "3"],
            ),
            (
                "pnpl_accuracy",
                "Points and lines: accuracy against PoseLib and CvxPnPL (bench_pnpl_accuracy.py)",
                "bench_pnpl_accuracy.py",
                ["--quick"],
            ),
            (
                "gravity",
                "A gravity prior: solve_pnp with and without it (bench_gravity.py)",
                "bench_gravity.py",
                ["--scenes", "5"],
            ),
            (
                "minimal",
                "Minimal solvers of points and lines (bench_minimal.py)",
                "bench_minimal.py",
                ["--samples", "100", "--repeats", "1"],
            ),
            (
                "sdpa_formulation",
                "The SDPA reference formulation's self-test (sdpa_formulation.py)",
                "sdpa_formulation.py",
                [],
            ),
            (
                "dropin",
                "The OpenCV drop-in vs cv2 (bench_dropin.py)",
                "bench_dropin.py",
                ["--quick"],
            ),
            (
                "lm",
                "LM from the certified start vs cv2 ITERATIVE (bench_lm.py)",
                "bench_lm.py",
                ["--quick"],
            ),
            (
                "wedges",
                "Wedges where Algorithm 1 is not tight (bench_wedges.py)",
                "bench_wedges.py",
                ["--wide", "2", "--ns", "20", "--rigs", "5"],
            ),
            (
                "in_front_sweep",
                "The in-front certificate vs a (q, t) oracle (sweep_in_front.py)",
                "sweep_in_front.py",
                ["--scenes", "60", "--rigs", "6", "--procs", "1"],
            ),
        ]
    else:
        spec = [
            ("core", "Core timing (bench_core.py)", "bench_core.py", ["--write"]),
            (
                "formulations",
                "Algorithm 1: image vs moment form (bench_formulations.py)",
                "bench_formulations.py",
                ["--write"],
            ),
            (
                "paper",
                "The paper's comparison: Alg. 1 vs NPnP (bench_paper.py)",
                "bench_paper.py",
                ["--write"],
            ),
            (
                "slices",
                "Algorithm 2, slices: Table 1 and timings (bench_slices.py)",
                "bench_slices.py",
                ["--write"],
            ),
            (
                "batch",
                "Batch throughput and memory (bench_batch.py)",
                "bench_batch.py",
                ["--write"],
            ),
            (
                "robust",
                "Robust pose: LO-RANSAC vs OpenCV vs poselib (bench_robust.py)",
                "bench_robust.py",
                ["--write"],
            ),
            (
                "accuracy",
                "Accuracy (bench_accuracy.py)",
                "bench_accuracy.py",
                ["--trials", "1000", "--write", "--out", str(out)],
            ),
            (
                "real",
                "Realistic inputs: pixels and camera models (bench_real.py)",
                "bench_real.py",
                ["--write"],
            ),
            # stdout only: the committed undistort.md and python_overhead.md also hold a
            # comparison with an older build (their own commands), which --write would drop
            (
                "undistort",
                "Undistortion per camera model (bench_undistort.py)",
                "bench_undistort.py",
                ["--n", "100", "10000", "100000"],
            ),
            (
                "simd",
                "The SIMD copies of the per-point kernels (bench_simd.py)",
                "bench_simd.py",
                ["--n", "10000"],
            ),
            ("overhead", "The Python call's overhead (bench_overhead.py)", "bench_overhead.py", []),
            (
                "generalized",
                "Multi-camera rigs (bench_generalized.py)",
                "bench_generalized.py",
                ["--write"],
            ),
            (
                "nontight",
                "Proofs beyond Algorithm 1 on the non-tight fixtures (bench_nontight.py)",
                "bench_nontight.py",
                ["--write"],
            ),
            ("pnpl", "Points and lines (bench_pnpl.py)", "bench_pnpl.py", ["--write"]),
            (
                "pnpl_accuracy",
                "Points and lines: accuracy against PoseLib and CvxPnPL (bench_pnpl_accuracy.py)",
                "bench_pnpl_accuracy.py",
                ["--trials", "500", "--write"],
            ),
            (
                "gravity",
                "A gravity prior: solve_pnp with and without it (bench_gravity.py)",
                "bench_gravity.py",
                ["--write"],
            ),
            (
                "minimal",
                "Minimal solvers of points and lines (bench_minimal.py)",
                "bench_minimal.py",
                ["--write"],
            ),
            (
                "sdpa_formulation",
                "The SDPA reference formulation's self-test (sdpa_formulation.py)",
                "sdpa_formulation.py",
                [],
            ),
            ("dropin", "The OpenCV drop-in vs cv2 (bench_dropin.py)", "bench_dropin.py", []),
            (
                "lm",
                "LM from the certified start vs cv2 ITERATIVE (bench_lm.py)",
                "bench_lm.py",
                ["--write"],
            ),
            (
                "wedges",
                "Wedges where Algorithm 1 is not tight (bench_wedges.py)",
                "bench_wedges.py",
                [],
            ),
            (
                "in_front_sweep",
                "The in-front certificate vs a (q, t) oracle (sweep_in_front.py)",
                "sweep_in_front.py",
                ["--write"],
            ),
        ]
    # the files each script writes with --write, so that files changed meanwhile by
    # something else (another run, an editor) are not taken for this step's results
    outputs = {
        "core": ("core.md",),
        "formulations": ("formulations.md",),
        "paper": ("paper*.md", "paper*.png"),
        "slices": ("slices.md",),
        "batch": ("batch.md",),
        "robust": ("robust.md",),
        "accuracy": ("accuracy*.md", "accuracy*.png"),
        "real": ("real.md", "real_time_vs_n.png"),
        "undistort": ("undistort.md",),
        "simd": (),
        "overhead": ("python_overhead.md",),
        "generalized": ("generalized.md",),
        "nontight": ("nontight.md",),
        "pnpl": ("pnpl.md",),
        "pnpl_accuracy": ("pnpl_accuracy.md", "pnpl_accuracy.png", "pnpl.md"),
        "gravity": ("gravity.md",),
        "minimal": ("minimal.md",),
        "sdpa_formulation": ("sdpa_formulation.md",),
        "dropin": (),
        "lm": ("lm.md",),
        "wedges": (),
        "in_front_sweep": ("in_front_sweep.md",),
    }
    steps = [Step(n, t, b / s, a, outputs=outputs[n]) for n, t, s, a in spec]
    steps.append(
        Step(
            "demo",
            "Demo pose picture (sospnp demo --plot)",
            None,
            ["demo", "--plot", str(Path(out) / "demo_pose.png")],
            module="sospnp",
            markdown=False,
            outputs=("demo_pose.png",),
        )
    )
    return steps


# ---------------------------------------------------------------------------------------------
# machine and versions


_cpu_model = common.cpu_model


def _memory_gib() -> float | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return int(line.split()[1]) / 2**20
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        return None


def machine_info() -> dict:
    """Platform, Python, CPU model, logical cores (and those usable here), memory, load."""
    info = {
        "platform": platform.platform(),
        "python": f"{platform.python_implementation()} {platform.python_version()}",
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
    }
    if hasattr(os, "sched_getaffinity"):
        info["usable cores"] = len(os.sched_getaffinity(0))
    mem = _memory_gib()
    info["memory"] = f"{mem:.1f} GiB" if mem is not None else "unknown"
    if common.loadavg() != "?":
        info["load average"] = common.loadavg()
    return info


def package_versions(packages=PACKAGES) -> dict:
    """Installed version of each package (importlib.metadata), 'not installed' otherwise."""
    from importlib import metadata

    out = {}
    for dists, label in packages:
        version = "not installed"
        for d in dists:
            try:
                version = metadata.version(d)
                if d != dists[0] and label != d:
                    version += f" ({d})"
                break
            except metadata.PackageNotFoundError:
                continue
        out[label] = version
    return out


# ---------------------------------------------------------------------------------------------
# running


def _snapshot(dirs) -> dict:
    snap = {}
    for d in dirs:
        d = Path(d)
        if d.is_dir():
            for p in d.iterdir():
                if p.is_file():
                    snap[p.resolve()] = p.stat().st_mtime_ns
    return snap


def _tail(text: str, lines: int = 25, chars: int = 3000) -> str:
    tail = "\n".join(text.rstrip().splitlines()[-lines:])
    return tail[-chars:]


def run_step(step: Step, watch=(), cwd: Path = ROOT, timeout: float | None = None) -> StepResult:
    """Run one step; ``watch``: folders whose new or changed files are recorded as written."""
    if step.script is not None and not Path(step.script).is_file():
        return StepResult(step, "skipped", stderr_tail=f"{step.script} not found")
    before = _snapshot(watch)
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    t0 = time.perf_counter()
    try:
        p = subprocess.run(
            step.command(),
            cwd=cwd,
            capture_output=True,
            text=True,
            env=env,
            timeout=timeout,
            check=False,
        )
        rc, stdout, stderr = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as exc:

        def _s(b):
            return b.decode(errors="replace") if isinstance(b, bytes) else (b or "")

        rc, stdout = None, _s(exc.stdout)
        stderr = _s(exc.stderr) + f"\n(timed out after {timeout:g} s)"
    except OSError as exc:
        rc, stdout, stderr = None, "", f"could not start: {exc}"
    seconds = time.perf_counter() - t0
    after = _snapshot(watch)
    written = sorted(
        p
        for p, m in after.items()
        if before.get(p) != m and (not step.outputs or any(p.match(g) for g in step.outputs))
    )
    status = "ok" if rc == 0 else "failed"
    return StepResult(
        step, status, seconds, stdout, _tail(stderr) if status != "ok" else "", rc, written
    )


def run_steps(steps, watch=(), timeout=None, verbose=False) -> list[StepResult]:
    """All steps in order, with a tqdm progress bar over them (plain lines without tqdm)."""
    try:
        from tqdm import tqdm
    except ImportError:
        tqdm = None
    bar = tqdm(total=len(steps), unit="step", desc="bench") if tqdm is not None else None
    results = []
    for i, step in enumerate(steps, 1):
        if bar is not None:
            bar.set_postfix_str(step.name)
        else:
            print(f"[{i}/{len(steps)}] {step.name}: {step.display()}", file=sys.stderr, flush=True)
        r = run_step(step, watch, timeout=timeout)
        results.append(r)
        msg = f"{step.name}: {r.status} ({r.seconds:.1f} s)"
        if r.status == "failed":
            msg += "\n" + r.stderr_tail
        if verbose and r.stdout:
            msg += "\n" + r.stdout.rstrip()
        if bar is not None:
            if verbose or r.status == "failed":
                bar.write(msg, file=sys.stderr)
            bar.update(1)
        else:
            print("  " + msg, file=sys.stderr, flush=True)
    if bar is not None:
        bar.close()
    return results


# ---------------------------------------------------------------------------------------------
# the report


_RULE = re.compile(r"^\|[\s:|-]+\|?$")
# SDPA's C++ core prints its numerical diagnostics on stdout: not part of any table
_NOISE = re.compile(r":: line \d+ in \S+\.(?:cpp|h)\s*$")
_NOISE_LINES = (
    "There are some possibilities.",
    "1. SDPA terminates",
    "2. The input problem",
    "3. Input matrices",
)
_QUOTES = "'" * 3  # stands in for a code fence inside the output
_IMAGE = re.compile(r"!\[([^\]]*)\]\(([^)\s]+)\)")


def extract_tables(text: str) -> list[str]:
    """The markdown tables (runs of lines starting with '|', header rule included) in text."""
    tables, cur = [], []
    for line in text.splitlines() + [""]:
        s = line.strip()
        if s.startswith("|"):
            cur.append(s)
            continue
        if len(cur) >= 2 and _RULE.match(cur[1]):
            tables.append("\n".join(cur))
        cur = []
    return tables


def headline(text: str) -> str:
    """The first table of text, with its caption when the paragraph before it ends in ':'."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if (
            line.strip().startswith("|")
            and i + 1 < len(lines)
            and _RULE.match(lines[i + 1].strip())
        ):
            table = extract_tables("\n".join(lines[i:]))[0]
            j = i - 1
            while j >= 0 and not lines[j].strip():
                j -= 1
            caption = lines[j].strip() if j >= 0 else ""
            if caption.endswith(":") and not caption.startswith(("#", "|")):
                return caption + "\n\n" + table
            return table
    return ""


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(Path(path).resolve(), Path(base).resolve())).as_posix()


def _plain(line: str) -> bool:
    s = line.strip()
    return bool(s) and not s.startswith(("|", "#", "- ", "* ", "![", "```", "<"))


def stdout_markdown(text: str, out: Path, written=()) -> str:
    """A step's stdout as markdown inside the report: headings two levels down, SDPA's
    diagnostic lines dropped, blank lines around tables, line breaks kept between plain lines,
    image links made relative to out (a figure in neither out nor ``written``, the files the
    step wrote, becomes text: quick runs do not write the committed figures)."""
    lines = [ln.rstrip() for ln in text.rstrip().splitlines()]
    kept = [ln for ln in lines if not (_NOISE.search(ln) or ln.startswith(_NOISE_LINES))]
    dropped = len(lines) - len(kept)
    body, in_table = [], False
    for k, line in enumerate(kept):
        is_table = line.strip().startswith("|")
        if is_table != in_table and body and body[-1].strip():
            body.append("")
        in_table = is_table
        if re.match(r"^#{1,4} ", line):
            line = "##" + line
        elif _plain(line) and k + 1 < len(kept) and _plain(kept[k + 1]):
            line += "  "  # markdown hard line break: keep the script's lines apart
        body.append(line)
    by_name = {Path(p).name: Path(p) for p in written}

    def fix(m):
        target = m.group(2)
        if "://" in target:
            return m.group(0)
        for f in (Path(out) / target, by_name.get(Path(target).name)):
            if f is not None and f.is_file():
                return f"![{m.group(1)}]({_rel(f, out)})"
        return f"(figure `{target}`: not written in this run)"

    md = _IMAGE.sub(fix, "\n".join(body)).strip()
    if dropped:
        md += f"\n\n({dropped} lines of SDPA solver diagnostics on stdout left out.)"
    return md


def render_report(
    results,
    *,
    out: Path,
    mode: str,
    command: str,
    machine: dict,
    versions: dict,
    date: datetime.datetime | None = None,
    total_seconds: float | None = None,
    root: Path = ROOT,
) -> str:
    """REPORT.md as a string. Per step: links to the .md files it wrote and their headline
    table, else its stdout as markdown; then the PNGs of ``out`` (and those the steps wrote
    elsewhere), embedded with relative links."""
    out = Path(out)
    date = date or datetime.datetime.now(datetime.timezone.utc)
    L = []
    P = L.append
    P(f"# sospnp benchmark report ({mode})")
    P("")
    P(f"- date: {date.astimezone(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M:%S')} UTC")
    P(f"- command: `{command}`")
    if total_seconds is not None:
        P(f"- total time: {total_seconds:.0f} s")
    n_failed = sum(r.status == "failed" for r in results)
    P(
        f"- steps: {len(results)}, {sum(r.status == 'ok' for r in results)} ok, {n_failed} failed, "
        f"{sum(r.status == 'skipped' for r in results)} skipped"
    )
    if mode == "quick":
        P(
            "- quick mode: smallest settings, a smoke test; the numbers are noisy and are not "
            "the committed results (those come from `python bench/report.py --full`)."
        )
    P("")
    P("## Machine")
    P("")
    for k, v in machine.items():
        P(f"- {k}: {v}")
    P("")
    P("## Package versions")
    P("")
    P("| package | version |")
    P("|---|---|")
    for k, v in versions.items():
        P(f"| {k} | {v} |")
    P("")
    P("## Summary")
    P("")
    P("| step | status | time (s) | command | results |")
    P("|---|---|---|---|---|")
    for r in results:
        links = ", ".join(
            f"[{p.name}]({_rel(p, out)})"
            for p in r.written
            if p.suffix in (".md", ".png") and p.name != "REPORT.md"
        )
        P(
            f"| {r.step.name} | {r.status} | {r.seconds:.1f} | `{r.step.display(root)}` | "
            f"{links or '-'} |"
        )
    P("")
    for r in results:
        P(f"## {r.step.title}")
        P("")
        P(
            f"`{r.step.display(root)}`: **{r.status}**"
            + (f" in {r.seconds:.1f} s" if r.status != "skipped" else "")
        )
        P("")
        if r.status == "skipped":
            P(f"Skipped: {r.stderr_tail or 'not available'}.")
            P("")
            continue
        mds = [p for p in r.written if p.suffix == ".md" and p.name != "REPORT.md"]
        for p in mds:
            P(f"Results: [{_rel(p, root)}]({_rel(p, out)})")
            P("")
        if r.status == "failed":
            P(f"Exit status {r.returncode}; the end of its stderr:")
            P("")
            P("```text")
            P(r.stderr_tail.rstrip().replace("```", _QUOTES) or "(empty)")
            P("```")
            P("")
        if mds and r.status == "ok":
            top = headline(r.stdout)
            if top:
                P(top)
                P("")
        elif r.stdout.strip() and r.step.markdown:
            P(stdout_markdown(r.stdout, out, r.written))
            P("")
        elif r.stdout.strip():
            P("```text")
            P(r.stdout.rstrip().replace("```", _QUOTES))
            P("```")
            P("")
    pngs = sorted(p.resolve() for p in out.glob("*.png")) if out.is_dir() else []
    for r in results:
        for p in r.written:
            if p.suffix == ".png" and p not in pngs:
                pngs.append(p)
    P("## Figures")
    P("")
    if not pngs:
        P("None.")
        P("")
    for p in pngs:
        P(f"![{p.stem}]({_rel(p, out)})")
        P("")
        P(f"*{p.name}*")
        P("")
    return "\n".join(L).rstrip() + "\n"


def write_report(path: Path, text: str) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def generate(
    steps, *, out: Path, mode: str, command: str, timeout=None, verbose=False, watch=None
) -> tuple[Path, list[StepResult]]:
    """Run ``steps`` and write ``out``/REPORT.md; returns its path and the step results."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if watch is None:  # quick runs write nothing into bench/results/ itself
        watch = {out} if mode == "quick" else {RESULTS, out}
    results = run_steps(steps, watch=watch, timeout=timeout, verbose=verbose)
    text = render_report(
        results,
        out=out,
        mode=mode,
        command=command,
        machine=machine_info(),
        versions=package_versions(),
        total_seconds=time.perf_counter() - t0,
    )
    return write_report(out / "REPORT.md", text), results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick",
        action="store_true",
        help="smallest settings (< 2 min); writes nothing into bench/results/",
    )
    mode.add_argument("--full", action="store_true", help="defaults and --write (the default)")
    ap.add_argument(
        "--out",
        type=Path,
        default=None,
        help="folder for REPORT.md (default bench/results, quick: bench/results/quick)",
    )
    ap.add_argument("--timeout", type=float, default=None, help="seconds per step (default none)")
    ap.add_argument("-v", "--verbose", action="store_true", help="echo each step's output")
    args = ap.parse_args(argv)
    quick = bool(args.quick)
    out = (args.out or (RESULTS / "quick" if quick else RESULTS)).resolve()
    argv_shown = sys.argv[1:] if argv is None else list(argv)
    command = (
        os.environ.get("SOSPNP_BENCH_COMMAND")
        or " ".join(["python bench/report.py", *(shlex.quote(a) for a in argv_shown)]).strip()
    )
    path, results = generate(
        build_steps(quick, out),
        out=out,
        mode="quick" if quick else "full",
        command=command,
        timeout=args.timeout,
        verbose=args.verbose,
    )
    failed = [r.step.name for r in results if r.status == "failed"]
    print(f"wrote {path}" + (f"; failed steps: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
