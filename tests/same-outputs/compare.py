#!/usr/bin/env python3
"""Compares two output folders of tests/same-outputs/run.sh (old binary vs new binary).

Usage: compare.py A B [--ignore-version] [--quiet]

Every file under A and B is compared: the same set of files (missing/extra reported), then
byte for byte; where the bytes differ, value for value by type (JSON, Parquet, text, .rrd,
images, videos) after the normalisations of the VOLATILE table below and nothing else.
Prints one line per file (`same`, `same (values)` or `DIFFERENT: why`) and exits 0 only when
every file is the same.

Run it with the venv ~/.cache/peristalsis-venv (tests/run.sh installs rerun-sdk there;
pyarrow for Parquet and Pillow for images are in it too, else
`~/.cache/peristalsis-venv/bin/pip install pyarrow==26.0.1 pillow==13.0.0`):

    ~/.cache/peristalsis-venv/bin/python tests/same-outputs/compare.py /tmp/a /tmp/b

Versions this was written and checked with: Python 3.11.7, pyarrow 26.0.1, pillow 13.0.0,
numpy 2.4.6, rerun-sdk 0.36.3 (`rerun rrd compare`), ffmpeg/ffprobe 5.1 (Debian 12).
Plain `python3` works too when those modules are importable; a file type whose tool is
missing is reported as DIFFERENT (never silently passed).
"""

from __future__ import annotations

import difflib
import fnmatch
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path

# ---------------------------------------------------------------------------------------
# VOLATILE: the only things ignored. Found empirically: run.sh twice with the same binary
# into two folders, compared; everything that still differed is listed here with the reason
# (or reported as nondeterminism in README.md). Paths are globs relative to the run folder.
#
# kind "text": regex -> replacement, applied to every line of a matching text file (logs,
#              Markdown, HTML, CSV) before the line-by-line comparison.
# kind "json": a key (name, anywhere in the document) whose value is replaced by "<volatile>"
#              in both files before the value-by-value comparison. None is needed: every
#              JSON file (fit.json, derived.json, run.json, manifest.json, batch-entry.json,
#              truth.json, ...) came out byte-identical in two runs of one binary.
# kind "rrd":  an (entity, component) of the recording left out of the row comparison.
# kind "note": what the .rrd comparison never looks at (documentation of cmp_rrd).
# kind "path": the absolute path of the run folder itself (A or B), replaced by <OUT> in
#              every text and JSON string: only `open` prints absolute paths.
# ---------------------------------------------------------------------------------------
VOLATILE = [
    # (kind, file glob, pattern, replacement, reason)
    ("path", "*", "<the run folder A or B, absolute>", "<OUT>",
     "absolute paths: `open` prints the canonical path of the result folder, so A and B differ"),
    ("text", "*.log", r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d+Z ", "<TIME> ",
     "timestamps: tracing's log lines (WARN ...) on stderr start with the wall-clock time"),
    ("text", "*-batch*.log", r" failed in \d+\.\d s; ", " failed in <T> s; ",
     "durations: batch's closing line gives its wall time"),
    ("text", "*-simulate*.log", r" s in \d+\.\d s wall; ", " s in <T> s wall; ",
     "durations: simulate's first line gives its wall time"),
    ("text", "*-controller-sweep*.log", r" steps in \d+\.\d s$", " steps in <T> s",
     "durations: controller sweep's closing line gives its wall time"),
    ("text", "out/*-controller-sweep/*/summary.md",
     r"(transient steps on `[^`]*`); \d+\.\d s\.", r"\1; <T> s.",
     "durations: the sweep's summary.md gives the sweep's wall time"),
    ("rrd", "*.rrd", "/__properties RecordingInfo:start_time", None,
     "timestamps: the recording's start time (wall clock when the SDK opened the recording)"),
    ("note", "*.rrd", "chunk ids, row ids, store (recording) ids, blueprint view/container ids",
     None, "recording ids: random or clock-based ids (TUIDs, UUIDs) are never compared; the "
     "blueprint's view/container UUIDs are relabelled by structure (relabel_uuids)"),
    ("note", "*.rrd", "log_time timeline; how rows are cut into chunks", None,
     "timestamps, batching: log_time is the wall clock of each log call, and the SDK's batcher "
     "cuts chunks on a timer, so chunk boundaries vary from run to run (rows are compared)"),
]

# Opt-in (--ignore-version): the crate version is printed by `--version`, in every HTML
# report (`Made by peristalsis X`, `<meta name="generator">`), in batch's settings
# fingerprint and in the MCAP header's library field. A pure refactor does not change it,
# so by default it IS compared; pass --ignore-version only if the version was bumped.
VERSION_RE = r"\b(peristalsis(?:-reports|-ingest)?[ /])\d+\.\d+\.\d+(?:-[0-9A-Za-z.]+)?"
VERSION_REPL = r"\1<VERSION>"

TEXT_EXT = {".log", ".rc", ".md", ".html", ".htm", ".csv", ".tsv", ".txt", ".toml", ".svg",
            ".css", ".py", ".sh"}
IMAGE_EXT = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"}
VIDEO_EXT = {".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v"}
MAX_DIFF_LINES = 30
MAX_LINE_SHOWN = 300


def rules(kind: str, rel: str):
    for k, glob, pat, repl, _ in VOLATILE:
        if k == kind and fnmatch.fnmatch(rel, glob):
            yield pat, repl


class Side:
    """One run folder."""

    def __init__(self, root: str):
        self.root = Path(root)
        self.abs = str(self.root.resolve())
        # The run folder's absolute path, as a whole path prefix only (not /tmp/a in /tmp/ab).
        self.abs_re = re.compile(re.escape(self.abs) + r"(?=[/\s\"'<>:]|$)")

    def unroot(self, s: str) -> str:
        return self.abs_re.sub("<OUT>", s) if self.abs != "/" else s

    def files(self) -> dict[str, Path]:
        out = {}
        for dirpath, dirnames, filenames in os.walk(self.root, followlinks=False):
            dirnames.sort()
            for name in filenames + [d for d in dirnames
                                     if os.path.islink(os.path.join(dirpath, d))]:
                p = Path(dirpath) / name
                out[str(p.relative_to(self.root))] = p
            # Folders too (an empty one, a left-over temporary one), as "<path>/".
            if Path(dirpath) != self.root:
                out[str(Path(dirpath).relative_to(self.root)) + "/"] = Path(dirpath)
        return out


# --------------------------------------------------------------------- normalisation
def norm_string(s: str, side: Side, rel: str, opts) -> str:
    s = side.unroot(s)
    if opts.ignore_version:
        s = re.sub(VERSION_RE, VERSION_REPL, s)
    for pat, repl in rules("text", rel):
        s = re.sub(pat, repl, s)
    return s


def norm_json(v, side: Side, rel: str, opts, volatile_keys: set[str]):
    if isinstance(v, dict):
        return {k: ("<volatile>" if k in volatile_keys
                    else norm_json(x, side, rel, opts, volatile_keys)) for k, x in v.items()}
    if isinstance(v, list):
        return [norm_json(x, side, rel, opts, volatile_keys) for x in v]
    if isinstance(v, str):
        s = side.unroot(v)
        if opts.ignore_version:
            s = re.sub(VERSION_RE, VERSION_REPL, s)
        return s
    return v


# --------------------------------------------------------------------- comparers
def cmp_text(a: Path, b: Path, rel: str, sa: Side, sb: Side, opts):
    ta = a.read_bytes().decode("utf-8", errors="surrogateescape")
    tb = b.read_bytes().decode("utf-8", errors="surrogateescape")
    la = [norm_string(x, sa, rel, opts) for x in ta.splitlines(keepends=True)]
    lb = [norm_string(x, sb, rel, opts) for x in tb.splitlines(keepends=True)]
    if la == lb:
        return True, None
    diff = []
    for line in difflib.unified_diff(la, lb, f"A/{rel}", f"B/{rel}", n=1):
        line = line.rstrip("\n")
        if len(line) > MAX_LINE_SHOWN:
            line = line[:MAX_LINE_SHOWN] + f"... ({len(line)} chars)"
        diff.append("    " + line)
        if len(diff) >= MAX_DIFF_LINES:
            diff.append("    ...")
            break
    first = next(i for i, (x, y) in enumerate(zip(la + [None], lb + [None])) if x != y)
    return False, f"text differs from line {first + 1}\n" + "\n".join(diff)


def json_diff(x, y, path="$"):
    """First difference between two parsed JSON values (exact: type and value), or None."""
    if type(x) is not type(y):
        return f"{path}: {type(x).__name__} {short(x)} vs {type(y).__name__} {short(y)}"
    if isinstance(x, dict):
        if list(x.keys()) != list(y.keys()):
            ka, kb = set(x), set(y)
            if ka != kb:
                return f"{path}: keys only in A {sorted(ka - kb)}, only in B {sorted(kb - ka)}"
            return f"{path}: key order {list(x)} vs {list(y)}"
        for k in x:
            d = json_diff(x[k], y[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(x, list):
        if len(x) != len(y):
            return f"{path}: length {len(x)} vs {len(y)}"
        for i, (p, q) in enumerate(zip(x, y)):
            d = json_diff(p, q, f"{path}[{i}]")
            if d:
                return d
        return None
    if isinstance(x, float):
        if (math.isnan(x) and math.isnan(y)) or struct.pack("<d", x) == struct.pack("<d", y):
            return None
        return f"{path}: {x!r} vs {y!r}"
    return None if x == y else f"{path}: {short(x)} vs {short(y)}"


def short(v, n=120):
    s = json.dumps(v) if not isinstance(v, str) else repr(v)
    return s if len(s) <= n else s[:n] + "..."


def load_json(p: Path):
    return json.loads(p.read_text(encoding="utf-8"),
                      parse_constant=lambda c: float(c))


def cmp_json(a: Path, b: Path, rel: str, sa: Side, sb: Side, opts):
    try:
        ja, jb = load_json(a), load_json(b)
    except Exception as e:  # not JSON after all (or broken): compare as text
        ok, why = cmp_text(a, b, rel, sa, sb, opts)
        return ok, None if ok else f"not parseable as JSON ({e}); {why}"
    keys = {pat for pat, _ in rules("json", rel)}
    na, nb = norm_json(ja, sa, rel, opts, keys), norm_json(jb, sb, rel, opts, keys)
    d = json_diff(na, nb)
    return d is None, d


def cmp_parquet(a: Path, b: Path, rel: str, sa, sb, opts):
    try:
        import numpy as np
        import pyarrow.parquet as pq
    except ImportError as e:
        return False, f"bytes differ and pyarrow is missing ({e})"
    ta, tb = pq.read_table(a), pq.read_table(b)
    if not ta.schema.equals(tb.schema, check_metadata=True):
        return False, f"schema differs:\n    A: {ta.schema}\n    B: {tb.schema}".replace(
            "\n", "\n    ")
    if ta.num_rows != tb.num_rows:
        return False, f"rows {ta.num_rows} vs {tb.num_rows}"
    for name in ta.column_names:
        ca, cb = ta[name].combine_chunks(), tb[name].combine_chunks()
        if ca.null_count != cb.null_count or \
                not np.array_equal(ca.is_null().to_numpy(zero_copy_only=False),
                                   cb.is_null().to_numpy(zero_copy_only=False)):
            return False, f"column {name}: nulls differ"
        import pyarrow as pa
        t = ca.type
        if pa.types.is_floating(t):
            va = ca.to_numpy(zero_copy_only=False)
            vb = cb.to_numpy(zero_copy_only=False)
            nn = ~ca.is_null().to_numpy(zero_copy_only=False)
            va, vb = va[nn], vb[nn]
            bits = "<u8" if t.bit_width == 64 else ("<u4" if t.bit_width == 32 else "<u2")
            both_nan = np.isnan(va) & np.isnan(vb)
            same = (va.view(bits) == vb.view(bits)) | both_nan
            if not same.all():
                i = int(np.argmin(same))
                return False, (f"column {name}: {int((~same).sum())} values differ, first at "
                               f"non-null index {i}: {va[i]!r} vs {vb[i]!r}")
        else:
            la, lb = ca.to_pylist(), cb.to_pylist()
            for i, (x, y) in enumerate(zip(la, lb)):
                d = json_diff(x, y, f"row {i}") if not (x is None and y is None) else None
                if d:
                    return False, f"column {name}: {d}"
    return True, None


def cmp_image(a: Path, b: Path, rel: str, sa, sb, opts):
    try:
        from PIL import Image
    except ImportError:
        return False, "bytes differ and Pillow is missing"
    with Image.open(a) as ia, Image.open(b) as ib:
        if (ia.mode, ia.size, getattr(ia, "n_frames", 1)) != \
                (ib.mode, ib.size, getattr(ib, "n_frames", 1)):
            return False, f"image {ia.mode} {ia.size} vs {ib.mode} {ib.size}"
        if ia.tobytes() != ib.tobytes():
            return False, "pixels differ"
    return True, None


def ffprobe_info(p: Path):
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-show_streams", "-show_format", "-of", "json", str(p)],
        capture_output=True, text=True, check=True).stdout
    info = json.loads(out)
    info.get("format", {}).pop("filename", None)
    return info


def framemd5(p: Path):
    out = subprocess.run(
        ["ffmpeg", "-nostdin", "-v", "error", "-i", str(p), "-map", "0", "-f", "framemd5", "-"],
        capture_output=True, text=True, check=True).stdout
    return [line for line in out.splitlines() if not line.startswith("#")]


def cmp_video(a: Path, b: Path, rel: str, sa, sb, opts):
    if not shutil.which("ffprobe") or not shutil.which("ffmpeg"):
        return False, "bytes differ and ffmpeg/ffprobe are missing"
    try:
        d = json_diff(ffprobe_info(a), ffprobe_info(b))
        if d:
            return False, f"ffprobe: {d}"
        fa, fb = framemd5(a), framemd5(b)
    except subprocess.CalledProcessError as e:
        return False, f"ffprobe/ffmpeg failed: {e.stderr.strip()[:300]}"
    if fa != fb:
        i = next(i for i, (x, y) in enumerate(zip(fa + [""], fb + [""])) if x != y)
        return False, f"decoded frames differ (framemd5 line {i}: {fa[i:i+1]} vs {fb[i:i+1]})"
    return True, None


def rerun_bin():
    here = Path(sys.executable).parent / "rerun"
    if here.exists():
        return str(here)
    venv = Path.home() / ".cache/peristalsis-venv/bin/rerun"
    if venv.exists():
        return str(venv)
    return shutil.which("rerun")


UUID_RE = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def rrd_rows(path: Path, kind: str, only_entity: str | None = None):
    """Chunk-independent content of an .rrd's stores of `kind` ("recording"/"blueprint"):
    per store (kind, application id) and its rows (entity, component, index values without
    `log_time`, value), sorted by entity, component, index values and logging order (row id).
    Chunk ids, row ids and store (recording) ids are left out: they are random or clock-based.
    """
    import pyarrow as pa
    import rerun.experimental as rre
    reader = rre.RrdReader(str(path))
    stores = reader.recordings() if kind == "recording" else reader.blueprints()
    ignored = {tuple(pat.split(" ", 1)) for k, _, pat, _, _ in VOLATILE if k == "rrd"}
    out = []
    for store in stores:
        rows = []
        for ch in reader.stream(store=store):
            if only_entity is not None and ch.entity_path != only_entity:
                continue
            rb = ch.to_record_batch()
            names = rb.schema.names
            kinds = {f.name: (f.metadata or {}).get(b"rerun:kind", b"").decode()
                     for f in rb.schema}
            rowid = (rb.column(names.index("rerun.controls.RowId")).to_pylist()
                     if "rerun.controls.RowId" in names else [b""] * rb.num_rows)
            idx = sorted(n for n in names if kinds[n] == "index" and n != "log_time")
            idxv = []
            for n in idx:  # timestamps/durations as their integer nanoseconds (exact)
                col = rb.column(names.index(n))
                if pa.types.is_temporal(col.type):
                    col = col.view(pa.int64())
                idxv.append(col.to_pylist())
            for n in names:
                if kinds[n] != "data" or (ch.entity_path, n) in ignored:
                    continue
                for i, v in enumerate(rb.column(names.index(n)).to_pylist()):
                    if v is None:  # a sparse column: nothing logged for n in this row
                        continue
                    t = tuple((k, str(iv[i])) for k, iv in zip(idx, idxv))
                    rows.append((ch.entity_path, n, t, rowid[i], v))
        rows.sort(key=lambda x: (x[0], x[1], x[2], x[3]))
        out.append(((store.kind, store.application_id), [(a, b, c, d) for a, b, c, _, d in rows]))
    return out


def relabel_uuids(stores):
    """Blueprint view/container ids are random UUIDs (text in entity paths, 16 bytes in
    values). Each is relabelled <idN> in the order a walk of the blueprint tree meets it: from
    the entities without an id (/viewport: root container), through each container's
    `contents` in order, then any id not reached in the order of the id-masked rows. So the
    structure (which view sits where, in which order) is compared, the random ids are not.
    """
    import uuid as _uuid
    found = set()
    for _, rows in stores:
        for r in rows:
            found.update(UUID_RE.findall(repr(r)))
    as_bytes = {tuple(_uuid.UUID(u).bytes): u for u in found}

    def sub(v):
        if isinstance(v, list):
            if len(v) == 16 and all(isinstance(x, int) for x in v) and tuple(v) in as_bytes:
                return "uuid:" + as_bytes[tuple(v)]
            return [sub(x) for x in v]
        if isinstance(v, tuple):
            return tuple(sub(x) for x in v)
        if isinstance(v, dict):
            return {k: sub(x) for k, x in v.items()}
        return v

    mask = lambda text: UUID_RE.sub("<id>", text)
    out = []
    for key, rows in stores:
        rows = [sub(r) for r in rows]
        by_id: dict[str, list] = {}
        roots = []
        for r in rows:
            ids = UUID_RE.findall(r[0])
            (by_id.setdefault(ids[0], []) if ids else roots).append(r)
        labels: dict[str, str] = {}

        def visit_rows(rs):
            for r in sorted(rs, key=lambda r: mask(repr(r))):
                for u in UUID_RE.findall(repr(r[3])):
                    visit(u)

        def visit(u):
            if u in labels:
                return
            labels[u] = f"<id{len(labels)}>"
            visit_rows(by_id.get(u, []))

        visit_rows(roots)
        for r in sorted(rows, key=lambda r: mask(repr(r))):
            for u in UUID_RE.findall(repr(r)):
                visit(u)
        text = [UUID_RE.sub(lambda m: labels[m.group(0)], repr(r)) for r in rows]
        out.append((key, sorted(text)))
    return out


def rows_diff(sa, sb, what):
    if [k for k, _ in sa] != [k for k, _ in sb]:
        return f"{what} stores {[k for k, _ in sa]} vs {[k for k, _ in sb]}"
    for (key, ra), (_, rb) in zip(sa, sb):
        if len(ra) != len(rb):
            return f"{what} {key}: {len(ra)} vs {len(rb)} rows"
        for x, y in zip(ra, rb):
            d = json_diff(x, y) if not isinstance(x, str) else (None if x == y else "")
            if d is not None:
                show = lambda r: short(r if isinstance(r, str) else repr(r), 300)
                return f"{what} {key}: first differing row\n    A: {show(x)}\n    B: {show(y)}"
    return None


def norm_rows(stores):
    # tuples -> lists so json_diff compares them (types kept exact)
    return [(k, [list(r) for r in rows]) for k, rows in stores]


def cmp_rrd(a: Path, b: Path, rel: str, sa, sb, opts):
    """Recording: `rerun rrd compare` (chunk by chunk, ignores log_time, row and chunk ids);
    where it fails, the rows (rrd_rows), which do not depend on how the SDK's batcher cut them
    into chunks. Then always the recording properties and the blueprint (rerun rrd compare
    reads neither)."""
    rr = rerun_bin()
    try:
        import rerun.experimental  # noqa: F401
    except ImportError as e:
        return False, f"bytes differ and rerun-sdk is missing ({e})"
    rr_ok = False
    if rr:
        r = subprocess.run([rr, "rrd", "compare", str(a), str(b)], capture_output=True,
                           text=True, timeout=600, stdin=subprocess.DEVNULL)
        rr_ok = r.returncode == 0
    if not rr_ok:
        d = rows_diff(norm_rows(rrd_rows(a, "recording")), norm_rows(rrd_rows(b, "recording")),
                      "recording")
        if d:
            return False, d
    else:
        d = rows_diff(norm_rows(rrd_rows(a, "recording", "/__properties")),
                      norm_rows(rrd_rows(b, "recording", "/__properties")), "properties")
        if d:
            return False, d
    d = rows_diff(relabel_uuids(rrd_rows(a, "blueprint")), relabel_uuids(rrd_rows(b, "blueprint")),
                  "blueprint")
    if d:
        return False, d
    return True, None


def cmp_bytes(a: Path, b: Path, rel: str, sa, sb, opts):
    da, db = a.read_bytes(), b.read_bytes()
    if opts.ignore_version:
        # Same-length placeholder so length-prefixed binary fields stay comparable.
        fix = lambda d: re.sub(rb"(peristalsis(?:-ingest)?/)\d+\.\d+\.\d+",
                               lambda m: m.group(1) + b"#" * (len(m.group(0)) - len(m.group(1))),
                               d)
        da, db = fix(da), fix(db)
        if da == db:
            return True, None
    if len(da) != len(db):
        return False, f"bytes differ (size {len(da)} vs {len(db)})"
    i = next(i for i, (x, y) in enumerate(zip(da, db)) if x != y)
    return False, f"bytes differ (same size {len(da)}, first at offset {i})"


def comparer(rel: str):
    ext = Path(rel).suffix.lower()
    if rel.endswith(".rc") or ext in TEXT_EXT:
        return cmp_text
    if ext == ".json":
        return cmp_json
    if ext == ".parquet":
        return cmp_parquet
    if ext == ".rrd":
        return cmp_rrd
    if ext in IMAGE_EXT:
        return cmp_image
    if ext in VIDEO_EXT:
        return cmp_video
    return cmp_bytes


def main(argv):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--ignore-version", action="store_true",
                    help="also normalise the crate version (only if it was bumped on purpose)")
    ap.add_argument("--quiet", action="store_true", help="print only the files that differ")
    opts = ap.parse_args(argv)
    sa, sb = Side(opts.a), Side(opts.b)
    for s in (sa, sb):
        if not s.root.is_dir():
            print(f"error: {s.root}: not a folder", file=sys.stderr)
            return 2
    fa, fb = sa.files(), sb.files()
    n_same = n_values = n_diff = 0
    for rel in sorted(set(fa) | set(fb)):
        if rel not in fb:
            print(f"{rel}: DIFFERENT: missing in B")
            n_diff += 1
            continue
        if rel not in fa:
            print(f"{rel}: DIFFERENT: extra in B (missing in A)")
            n_diff += 1
            continue
        a, b = fa[rel], fb[rel]
        if rel.endswith("/"):  # a folder in both
            n_same += 1
            if not opts.quiet:
                print(f"{rel}: same")
            continue
        if a.is_symlink() or b.is_symlink():
            ta = os.readlink(a) if a.is_symlink() else None
            tb = os.readlink(b) if b.is_symlink() else None
            if ta == tb:
                n_same += 1
                if not opts.quiet:
                    print(f"{rel}: same")
            else:
                n_diff += 1
                print(f"{rel}: DIFFERENT: symlink {ta} vs {tb}")
            continue
        if a.read_bytes() == b.read_bytes():
            n_same += 1
            if not opts.quiet:
                print(f"{rel}: same")
            continue
        try:
            ok, why = comparer(rel)(a, b, rel, sa, sb, opts)
        except Exception as e:  # a comparer that breaks never passes a file
            ok, why = False, f"comparison failed: {type(e).__name__}: {e}"
        if ok:
            n_values += 1
            if not opts.quiet:
                print(f"{rel}: same (values)")
        else:
            n_diff += 1
            print(f"{rel}: DIFFERENT: {why}")
    total = n_same + n_values + n_diff
    print(f"\n{total} files: {n_same} same, {n_values} same (values), {n_diff} DIFFERENT")
    return 0 if n_diff == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
