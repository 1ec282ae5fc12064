"""`typst compile` for the report, through typst's Python binding (PyPI `typst`).

The xtask renders the report with the typst CLI when one of the pinned version is on
PATH; otherwise with this script, which takes the same arguments (the subset the xtask
passes) and hands them to the same compiler, typst 0.15.1 as a prebuilt wheel: a pip
install of seconds instead of the CLI's eight-minute `cargo install`.

    python typst_compile.py --version
    python typst_compile.py compile --root R [--ignore-system-fonts] [--font-path F]...
        [--creation-timestamp T] [--input KEY=VALUE]... INPUT OUTPUT

Errors and warnings are printed as the CLI prints them; an error exits with status 1.
"""

import argparse
import json
import sys

import typst


def main() -> int:
    if sys.argv[1:] == ["--version"]:
        # as the CLI prints it: the compiler's own version, not the binding's
        version = json.loads(typst.Compiler().eval("str(sys.version)", format="json"))
        print(f"typst {version} (Python binding {typst.__version__})")
        return 0
    p = argparse.ArgumentParser(prog="typst_compile.py")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("compile")
    c.add_argument("--root")
    c.add_argument("--ignore-system-fonts", action="store_true")
    c.add_argument("--font-path", action="append", default=[])
    c.add_argument("--creation-timestamp", type=int)
    c.add_argument("--input", dest="inputs", action="append", default=[])
    c.add_argument("source")
    c.add_argument("output")
    a = p.parse_args()
    inputs = {}
    for kv in a.inputs:
        key, sep, value = kv.partition("=")
        if not sep or not key:
            p.error(f"--input {kv!r}: expected KEY=VALUE")
        inputs[key] = value
    try:
        compiler = typst.Compiler(
            root=a.root,
            font_paths=a.font_path,
            ignore_system_fonts=a.ignore_system_fonts,
            sys_inputs=inputs,
        )
        _, warned = compiler.compile_with_warnings(
            input=a.source,
            output=a.output,
            format="pdf",
            timestamp=a.creation_timestamp,
        )
    except typst.TypstError as e:
        print(e.diagnostic or f"error: {e.message}", file=sys.stderr)
        for h in e.hints:
            print(f"  hint: {h}", file=sys.stderr)
        return 1
    for w in warned:
        print(w.diagnostic or f"warning: {w.message}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
