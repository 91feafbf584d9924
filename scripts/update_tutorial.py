"""Re-run docs/tutorial.md as tests/test_tutorial.py does and rewrite each console block whose
output no longer matches with what the command prints now (keeping the `…` lines that still
match).  Review the diff: the prose around a block may quote its numbers.

    .venv/bin/python scripts/update_tutorial.py
"""
import os
import pathlib
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from test_tutorial import TUTORIAL, mask_wall_time, matches  # noqa: E402


def main() -> int:
    text = TUTORIAL.read_text()
    env = dict(os.environ, PATH=f"{pathlib.Path(sys.executable).parent}:{os.environ['PATH']}", PYTHONUNBUFFERED="1")
    out, pos, changed = [], 0, 0
    with tempfile.TemporaryDirectory() as tmp:
        for m in re.finditer(r"(<!-- file: (\S+) -->\n)?```(\w+)\n(.*?)```", text, re.S):
            name, lang, body = m.group(2), m.group(3), m.group(4)
            if name:
                (pathlib.Path(tmp) / name).write_text(body)
                continue
            if lang != "console":
                continue
            chunks = re.split(r"^\$ ", body, flags=re.M)
            new_body = chunks[0]
            for chunk in chunks[1:]:
                command, _, expected = chunk.partition("\n")
                p = subprocess.run(command, shell=True, cwd=tmp, env=env, stdout=subprocess.PIPE,
                                   stderr=subprocess.STDOUT, text=True, timeout=600)
                got = mask_wall_time(p.stdout.replace(tmp, "…"))
                if matches(expected.rstrip("\n"), p.stdout):
                    new_body += "$ " + chunk
                else:
                    changed += 1
                    print(f"updated: $ {command}")
                    new_body += f"$ {command}\n{got.rstrip()}\n"
            out.append(text[pos:m.start(4)] + new_body)
            pos = m.end(4)
    out.append(text[pos:])
    TUTORIAL.write_text("".join(out))
    print(f"{changed} block(s) updated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
