"""Reproduce the paper's validation (Table 1, the closure curve, the cross-checks): a plain script
doing exactly what `monolithic-fsi validate` does, with the same options.

    python validation/table1.py                 # full run: validation/out/*, docs/validation.md
    python validation/table1.py --quick         # a quick look (docs not rewritten)
    python validation/table1.py --help

See monolithic_fsi/studies/validation.py and docs/validation.md.
"""
import sys

from monolithic_fsi.commands import main

if __name__ == "__main__":
    sys.exit(main(["validate", *sys.argv[1:]]))
