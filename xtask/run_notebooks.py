"""Executes the evcxr notebooks headless (nbclient) for `cargo xtask notebooks`.

usage: run_notebooks.py (check|write) NOTEBOOK...

check: executes each notebook and fails if any cell errs or if the outputs differ from the
       ones stored in the file (stale outputs); the file is not changed.
write: executes each notebook and writes it back with its outputs.
"""
import os
import sys
import time

import nbformat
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


def main():
    mode, paths = sys.argv[1], sys.argv[2:]
    failed = False
    for path in paths:
        start = time.time()
        nb = nbformat.read(path, as_version=4)
        stored = outputs(nb)
        client = NotebookClient(
            nb,
            timeout=1800,
            kernel_name="rust",
            resources={"metadata": {"path": os.path.dirname(os.path.abspath(path))}},
        )
        try:
            client.execute()
        except CellExecutionError as e:
            print(f"{path}: a cell failed:\n{e}", file=sys.stderr)
            failed = True
            continue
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
        print(f"{path}: executed in {time.time() - start:.0f} s", file=sys.stderr)
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
