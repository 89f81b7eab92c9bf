#!/usr/bin/env python3
"""Check the README's and the user guide's internal links: every relative link names a file that
exists, and every #anchor a heading of the page it points into (GitHub's and mdBook's slugs).
External links (http, https, mailto) are not followed. Exit status 1, naming each broken link."""

import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^\s*(```|~~~)")


def slug(heading):
    h = heading.strip().lower()
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def anchors(path):
    out, fenced = set(), False
    for line in path.read_text().splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        m = re.match(r"^#{1,6} (.*)$", line)
        if m and not fenced:
            out.add(slug(m.group(1)))
    return out


def links(path):
    fenced = False
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if fenced:
            continue
        # Inline code is not a link.
        for m in LINK.finditer(re.sub(r"`[^`]*`", "``", line)):
            yield n, m.group(1)


def main():
    pages = [ROOT / "README.md"] + sorted((ROOT / "docs" / "src").glob("*.md"))
    bad = []
    for page in pages:
        for n, target in links(page):
            if re.match(r"^(https?|mailto):", target):
                continue
            file, _, anchor = target.partition("#")
            dest = (page.parent / file).resolve() if file else page
            where = f"{page.relative_to(ROOT)}:{n}: {target}"
            if not dest.exists():
                bad.append(f"{where}: {file} does not exist")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                bad.append(f"{where}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    for b in bad:
        print(b)
    print(f"links: {len(pages)} pages checked, {len(bad)} broken")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
