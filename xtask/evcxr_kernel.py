"""The Rust kernel of the project's notebooks: evcxr_jupyter on a persistent work directory.

usage: evcxr_kernel.py EVCXR_JUPYTER CONNECTION_FILE   (from the kernelspec `cargo xtask
       notebooks` and `cargo xtask lab` write under the target directory)

Every notebook starts with the same `:dep hhra = { path = ".." }` line. In evcxr's default
temporary directory each kernel builds hhra afresh; on a persistent one the build is kept and
cargo rebuilds hhra only where its sources changed (cargo's own fingerprints, so an edited
hhra is never served stale: `run_notebooks.py stale-check` holds it). evcxr does not lock
its directory, and two kernels on one would overwrite each other's crate, so each running
kernel takes the first free directory of a pool, `$HHRA_EVCXR_POOL/kernel-<k>`, held by an
flock on `kernel-<k>.lock` for the kernel's life: the headless runs, one notebook after
another, always get `kernel-0`; notebooks open side by side in JupyterLab get one each.
"""
import fcntl
import os
import sys


def main():
    evcxr, connection_file = sys.argv[1], sys.argv[2]
    pool = os.environ["HHRA_EVCXR_POOL"]
    os.makedirs(pool, exist_ok=True)
    for k in range(64):
        work = os.path.join(pool, f"kernel-{k}")
        fd = os.open(work + ".lock", os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        # the lock lives as long as the kernel: the descriptor survives the exec
        os.set_inheritable(fd, True)
        os.makedirs(work, exist_ok=True)
        os.environ["EVCXR_TMPDIR"] = work
        # evcxr's `:cache` keeps each crate's dep-info with the paths of the directory it
        # was first built in; from a temporary directory since deleted, cargo finds them
        # missing and rebuilds a dozen crates (hhra with them) in every cell. A cache of
        # the pool's own, filled from the pool's directories, names paths that exist.
        os.environ["XDG_CACHE_HOME"] = os.path.join(pool, "cache")
        os.execv(evcxr, [evcxr, "--control_file", connection_file])
    sys.exit(f"evcxr_kernel: all 64 work directories under {pool} are in use")


if __name__ == "__main__":
    main()
