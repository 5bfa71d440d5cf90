"""The documentation's own checks: the README stays short, every relative Markdown link in README.md and docs/ points
at a file inside the repository (and, with an #anchor into a Markdown file, at one of its headings, slugged as GitHub
does), and the README and the sweeps spell the configuration keys as the code reads them now. Links to http(s) are
not checked."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path
from urllib.parse import unquote

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
SWEEPS = sorted((ROOT / "sweeps").glob("*.sh"))

FENCE = re.compile(r"^\s*(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(.+?)\1", re.S)
INLINE_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]*)>?(?:\s+(?:\"[^\"]*\"|'[^']*'))?\s*\)")
REFERENCE = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s.*)?$", re.M)
HEADING = re.compile(r"^ {0,3}#{1,6}\s+(.*?)\s*#*\s*$")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")

# Keys as the code spelled them before the structured configs (renamed: train.extensions.*, rollouts.*, runtime.*)
RENAMED = ["train.planner_labels", "train.planner_label_ties", "train.free_rollouts", "train.q_task_ties",
           "train.shove_tolerance", "train.ema_decay", "train.recovery_pushes", "train.negative_blame",
           "train.rollout_every", "train.temperature", "train.eta", "train.rollout_max_steps"]
# Removed options (measured no gain): only the notes may name them, as history
REMOVED = ["train.keep_goals", "train.relabel_detours", "train.final_fit_minutes", "train.final_fit_fresh_task",
           "train.lr_decay_start", "train.lr_final_scale", "train.shove_measure", "train.stall_steps",
           "train.planner_label_negatives", "train.task_steps_per_iteration", "domain.predicate_inputs",
           "domain.motion_fine_inputs", "domain.task_inputs", "domain.plan_order=clear_legs",
           "domain.plan_order=unblocked_object_legs"]


def prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks (fences blanked, so line numbers stay)."""
    out, fence = [], False
    for line in text.split("\n"):
        if FENCE.match(line):
            fence = not fence
            out.append("")
        else:
            out.append("" if fence else line)
    return out


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text: inline markup dropped, lower case, punctuation removed (letters,
    digits, '_' and '-' kept), spaces to '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links and images: their text
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading's anchor, duplicates numbered as GitHub numbers them (-1, -2, …)."""
    seen: dict[str, int] = {}
    out = set()
    for line in prose_lines(text):
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(1))
        n = seen.get(base, 0)
        out.add(base if n == 0 else f"{base}-{n}")
        seen[base] = n + 1
    return out


def links(text: str) -> list[str]:
    """The targets of the inline links, images and reference definitions outside code."""
    prose = CODE_SPAN.sub(lambda m: " " * len(m.group(0)), "\n".join(prose_lines(text)))
    return [m.group(1) for m in INLINE_LINK.finditer(prose)] + REFERENCE.findall(prose)


def broken_links(text: str, source: Path, root: Path = ROOT) -> list[str]:
    """What is wrong with each relative link of ``text`` (the Markdown of ``source``): empty, escaping ``root``,
    pointing at nothing, or an #anchor that no heading of its Markdown target has."""
    problems = []
    for target in links(text):
        if SCHEME.match(target):  # http(s), mailto: not checked
            continue
        path_part, _, anchor = target.partition("#")
        if not path_part and not anchor:
            problems.append(f"{target!r}: empty link")
            continue
        if path_part:
            base = root if path_part.startswith("/") else source.parent
            resolved = (base / unquote(path_part.lstrip("/"))).resolve()
            if not resolved.is_relative_to(root.resolve()):
                problems.append(f"{target!r}: outside the repository ({resolved})")
                continue
            if not resolved.exists():
                problems.append(f"{target!r}: no such file ({resolved.relative_to(root.resolve())})")
                continue
        if anchor and (not path_part or (resolved.is_file() and resolved.suffix == ".md")):
            headings = anchors(resolved.read_text()) if path_part else anchors(text)
            if unquote(anchor).lower() not in headings:
                problems.append(f"{target!r}: no heading with the anchor #{anchor} in {resolved.name if path_part else source.name}")
    return problems


def test_the_pages_are_found():
    assert (ROOT / "README.md").is_file()
    assert ROOT / "docs" / "architecture.md" in PAGES and ROOT / "docs" / "results.md" in PAGES


def test_readme_is_short():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) < 150, f"README.md has {len(lines)} lines; move detail into docs/"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    assert broken_links(page.read_text(), page) == []


def test_the_links_are_seen():
    """The parser finds the README's links (a check that sees none would pass vacuously)."""
    found = links((ROOT / "README.md").read_text())
    assert "docs/architecture.md" in found and "docs/results.md#pick2d-1-object" in found, found


def test_the_link_check_can_fail(tmp_path):
    """The same helper on a synthetic page: broken links are reported, good ones are not."""
    root = tmp_path / "repo"
    (root / "docs").mkdir(parents=True)
    (root / "docs" / "other.md").write_text("# Other page\n\n## Ensembles of two (`policy.task_members`)\n")
    (tmp_path / "outside.md").write_text("# Outside\n")
    page = root / "docs" / "page.md"
    text = "\n".join([
        "# A page", "## Same heading", "## Same heading",
        "[good](other.md) [good](other.md#other-page) [good](other.md#ensembles-of-two-policytask_members)",
        "[good](#a-page) [good](#same-heading-1) [good](/docs/other.md) ![good](other.md) [web](https://example.com/x)",
        "[missing](nope/missing.md)", "[escape](../../outside.md)", "[anchor](other.md#no-such-heading)",
        "[self](#nowhere)", "[empty]()",
        "`[in code](also/missing.md)`", "```", "[in a fence](fenced/missing.md)", "```",
    ])
    problems = broken_links(text, page, root)
    assert len(problems) == 5, problems
    for needle in ("nope/missing.md", "outside the repository", "#no-such-heading", "#nowhere", "empty link"):
        assert any(needle in p for p in problems), (needle, problems)


def test_slugs_follow_github():
    assert slug("Ensembles of two (`policy.task_members`, `policy.motion_members`)") == \
        "ensembles-of-two-policytask_members-policymotion_members"
    assert slug("robosuite: the TAMP expert") == "robosuite-the-tamp-expert"
    assert slug("pick2d, 2 objects (pick2d_2obj)") == "pick2d-2-objects-pick2d_2obj"
    assert slug("A [link](x.md) – and 1.23×") == "a-link--and-123"


def key_mentions(text: str, keys: list[str]) -> list[str]:
    return [k for k in keys if re.search(r"(?<![\w.])" + re.escape(k) + r"(?![\w])", text)]


@pytest.mark.parametrize("path", [ROOT / "README.md", *SWEEPS, *PAGES[1:]], ids=lambda p: str(p.relative_to(ROOT)))
def test_no_old_key_spellings(path):
    assert key_mentions(path.read_text(), RENAMED) == [], "renamed: train.extensions.*, rollouts.*, runtime.rollout_every"


@pytest.mark.parametrize("path", [ROOT / "README.md", *SWEEPS], ids=lambda p: str(p.relative_to(ROOT)))
def test_no_removed_options(path):
    assert key_mentions(path.read_text(), REMOVED) == []


def test_the_key_check_can_fail():
    text = "python run.py train.ema_decay=0.999 train.extensions.planner_labels=true domain.plan_order=clear_legs"
    assert key_mentions(text, RENAMED) == ["train.ema_decay"]
    assert key_mentions(text, REMOVED) == ["domain.plan_order=clear_legs"]


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash")
@pytest.mark.parametrize("script", SWEEPS, ids=lambda p: p.name)
def test_sweeps_parse(script):
    result = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


DOC_MENTION = re.compile(r"(docs/[\w./-]+\.md)(#[\w-]+)?")


def test_the_code_and_conf_point_at_sections_that_exist():
    """Every ``docs/….md#anchor`` the package, run.py or conf/ names (the schema's extensions name where each was
    measured) is a file of the repository with that heading."""
    sources = [ROOT / "run.py", *(ROOT / "tamp_ocp").rglob("*.py"), *(ROOT / "conf").rglob("*.yaml")]
    mentions = [(src, m.group(1), m.group(2)) for src in sources for m in DOC_MENTION.finditer(src.read_text())]
    schema = (ROOT / "tamp_ocp" / "schema.py").read_text()  # its extensions' comments: (#anchor) into the notes
    mentions += [(ROOT / "tamp_ocp" / "schema.py", "docs/notes/learning_pick2d.md", m.group(1)) for m in re.finditer(r"\((#[\w-]+)\)", schema)]
    assert sum(bool(anchor) for _, _, anchor in mentions) > 5  # the schema's links are found
    bad = [f"{src.relative_to(ROOT)}: {page}{anchor or ''}" for src, page, anchor in mentions
           if not (ROOT / page).is_file() or (anchor and anchor[1:] not in anchors((ROOT / page).read_text()))]
    assert not bad, bad
