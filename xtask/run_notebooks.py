"""Executes the evcxr notebooks headless (nbclient) for `cargo xtask notebooks`.

usage: run_notebooks.py (check|write) [--kernel-each] NOTEBOOK...
       run_notebooks.py stale-check PROJECT_ROOT WORK_DIR

check: executes each notebook and fails if any cell errs or if the outputs differ from the
       ones stored in the file (stale outputs); the file is not changed.
write: executes each notebook and writes it back with its outputs.

The notebooks run one after another in one kernel, emptied by evcxr's `:clear` before each
but the first: every variable, item, `use` and dependency is gone, so a notebook that
leans on an earlier one's state fails as it would alone, while the compiled dependencies
and the kernel's start are kept. `--kernel-each` gives every notebook a kernel of its own,
as a user who opens one gets.
stale-check: the kernels' persistent build never serves an edited hhra: a scratch copy of
       the project in WORK_DIR, a notebook that prints one of its public constants, the
       constant edited, the notebook executed again on the same work directory; fails
       unless the second run prints the new value.

The kernel is the project's (`rust` through JUPYTER_PATH, `xtask/evcxr_kernel.py`); the
notebooks run one after another, so they share one persistent work directory.
"""
import os
import re
import shutil
import sys
import time
from datetime import datetime

import nbformat
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError


def outputs(nb):
    """The outputs of every code cell, without counters and metadata."""
    result = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        cell_out = []
        for o in cell.get("outputs", []):
            kept = {"output_type": o.get("output_type")}
            if o.get("name") == "stderr":
                continue
            for key in ("name", "text", "data", "ename", "evalue"):
                if key in o:
                    kept[key] = o[key]
            cell_out.append(kept)
        result.append(cell_out)
    return result


def cell_seconds(nb):
    """Each code cell's time from input to reply (nbclient's `execution` timestamps)."""
    seconds = []
    for cell in nb.cells:
        ex = cell.get("metadata", {}).get("execution", {})
        a, b = ex.get("iopub.execute_input"), ex.get("shell.execute_reply")
        if cell.cell_type == "code" and a and b:
            parse = lambda x: datetime.fromisoformat(x.replace("Z", "+00:00"))
            seconds.append((parse(b) - parse(a)).total_seconds())
    return seconds


def execute(nb, cwd, km=None):
    """Executes `nb` in `cwd` with the project's Rust kernel (a new one, or `km`'s, started
    if it is not and left running); the outputs of its code cells."""
    client = NotebookClient(
        nb, timeout=1800, kernel_name="rust", km=km, resources={"metadata": {"path": cwd}}
    )
    try:
        client.execute()
    finally:
        if km is not None and client.kc is not None:
            client.kc.stop_channels()
    return outputs(nb)


def clear(km, cwd):
    """Empties the kernel of `km` (evcxr's `:clear`), failing if the kernel refuses."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(":clear")]
    for cell in execute(nb, cwd, km):
        for o in cell:
            if o.get("output_type") == "error":
                sys.exit(f"run_notebooks: `:clear` failed: {o.get('evalue')}")


def stale_check(root, work):
    """See the module's doc: `stale-check`."""
    start = time.time()
    scratch = os.path.join(work, "hhra")
    shutil.rmtree(scratch, ignore_errors=True)
    os.makedirs(scratch)
    # copied without their times: a copy keeping the project's (older) modification times
    # is older than the kept build of an earlier run's edited copy, and cargo, which
    # compares times, would serve that build (it did: a second CI run on one target
    # directory printed the edited value before the edit)
    for name in ("Cargo.toml", "README.md"):
        shutil.copy(os.path.join(root, name), scratch)
    for name in ("src", "benches", "assets"):
        shutil.copytree(
            os.path.join(root, name), os.path.join(scratch, name), copy_function=shutil.copy
        )
    constant = os.path.join(scratch, "src", "sampling.rs")
    pattern = re.compile(r"pub const MAX_SAMPLES: usize = ([0-9_]+);")
    text = open(constant).read()
    found = pattern.search(text)
    if not found:
        sys.exit(f"stale-check: no `pub const MAX_SAMPLES` in {constant}")
    before = int(found.group(1).replace("_", ""))
    after = before + 1
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        # the notebooks' own first lines, so the dependencies' build is the one they share
        nbformat.v4.new_code_cell(
            f':opt 2\n:cache 4000\n:dep hhra = {{ path = "{scratch}" }}'
        ),
        nbformat.v4.new_code_cell("println!(\"{}\", hhra::sampling::MAX_SAMPLES);"),
    ]
    printed = []
    for expected in (before, after):
        if expected == after:
            open(constant, "w").write(pattern.sub(f"pub const MAX_SAMPLES: usize = {after};", text))
        out = execute(nbformat.from_dict(nb), work)
        value = "".join(o.get("text", "") for o in out[1] if o.get("name") == "stdout").strip()
        printed.append(value)
        if value != str(expected):
            sys.exit(
                f"stale-check: the notebook printed {value!r} where hhra's constant is "
                f"{expected} (the runs printed {printed}): a stale build served an edited hhra"
            )
    print(
        f"stale-check: an edited hhra is rebuilt ({before} then {after}) "
        f"in {time.time() - start:.0f} s",
        file=sys.stderr,
    )


def run_one(mode, path, km, clear_first):
    """Executes one notebook (in `km`'s kernel, emptied first if `clear_first`; in a kernel
    of its own where `km` is None) and checks or writes its outputs; whether it failed."""
    start = time.time()
    nb = nbformat.read(path, as_version=4)
    stored = outputs(nb)
    cwd = os.path.dirname(os.path.abspath(path))
    try:
        if clear_first:
            clear(km, cwd)
        execute(nb, cwd, km)
    except CellExecutionError as e:
        print(f"{path}: a cell failed:\n{e}", file=sys.stderr)
        return True
    failed = False
    code_cells = [c for c in nb.cells if c.cell_type == "code"]
    for i, cell in enumerate(code_cells):
        # evcxr reports cargo's build progress on stderr; it depends on what is cached,
        # so it is neither stored nor compared (a failing cell raises above)
        cell["outputs"] = [o for o in cell.get("outputs", []) if o.get("name") != "stderr"]
        for o in cell["outputs"]:
            if o.get("output_type") == "error":
                print(f"{path}: code cell {i + 1} failed: {o.get('evalue')}", file=sys.stderr)
                failed = True
    fresh = outputs(nb)
    if mode == "check":
        if fresh != stored:
            first = next(i for i, (a, b) in enumerate(zip(fresh, stored + [None] * len(fresh))) if a != b)
            print(
                f"{path}: stored outputs are stale (code cell {first + 1} differs); "
                "run `cargo xtask notebooks --write` and commit",
                file=sys.stderr,
            )
            failed = True
    else:
        nbformat.write(nb, path)
    cells = cell_seconds(nb)
    first = f"; first cell {cells[0]:.1f} s, the others {' '.join(f'{c:.1f}' for c in cells[1:])} s" if cells else ""
    kernel = "its own kernel" if km is None else ("the shared kernel, cleared" if clear_first else "a new shared kernel")
    print(f"{path}: executed in {time.time() - start:.0f} s ({kernel}){first}", file=sys.stderr)
    return failed


def run(mode, paths, shared):
    """Executes the notebooks `paths`, in one kernel if `shared` (a new one where the last
    died), checking or writing their outputs (`mode`); whether any failed."""
    failed = False
    km = None
    try:
        for path in paths:
            reuse = km is not None and km.has_kernel and km.is_alive()
            if shared and not reuse:
                if km is not None:
                    print(f"{path}: the shared kernel died; a new one", file=sys.stderr)
                    km.cleanup_resources()
                # started by the first notebook, in its directory
                km = KernelManager(kernel_name="rust")
            failed |= run_one(mode, path, km, reuse)
    finally:
        if km is not None and km.has_kernel:
            km.shutdown_kernel(now=False)
    return failed


def main():
    mode, args = sys.argv[1], sys.argv[2:]
    if mode == "stale-check":
        stale_check(*args)
        return
    paths = [a for a in args if a != "--kernel-each"]
    shared = len(paths) == len(args)
    sys.exit(1 if run(mode, paths, shared) else 0)


if __name__ == "__main__":
    main()
