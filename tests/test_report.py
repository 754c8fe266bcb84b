"""Report captions (report/*.rst) render as Snakemake's --report renders them, without docutils errors.

Snakemake fills a caption's Jinja fields from ``snakemake.config`` and converts the result with
docutils; a docutils problem (an RST substitution such as ``|tau|``, a broken literal, a bad
indent) lands as a red "(ERROR/3)" or "(WARNING/2)" box in the HTML report. Here every caption of
every rule is rendered with the validated config of each scene (no tool run needed), and any
docutils message of level WARNING or above, or a Jinja field missing from the config, fails.
"""
import functools
import io
import re

import pytest

from workflow_scripts.common.config import REPO_ROOT, SCENES_DIR, load_config
from workflow_scripts.common.validation import validate_config

REPORT = REPO_ROOT / "report"
CAPTIONS = sorted(REPORT.glob("*.rst"))
SCENES = ["ci", "uniform-feed", "analytical", "uniform-sweep"]


def _referenced_captions():
    text = "\n".join(p.read_text() for p in (REPO_ROOT / "rules").glob("*.smk"))
    text += (REPO_ROOT / "Snakefile").read_text()
    return set(re.findall(r"report/([A-Za-z0-9_.-]+\.rst)", text))


def test_every_caption_a_rule_names_exists_and_every_caption_is_used():
    names = {p.name for p in CAPTIONS}
    referenced = _referenced_captions()
    assert referenced, "no report captions found in the rules"
    assert referenced <= names, f"captions named by a rule but missing: {sorted(referenced - names)}"
    assert names <= referenced, f"caption files no rule uses: {sorted(names - referenced)}"


@functools.lru_cache(maxsize=None)
def scene_config(scene):
    assert (SCENES_DIR / f"{scene}.yaml").is_file(), f"scene {scene} missing"
    return validate_config(load_config(scene))


def render(path, config):
    """(html body, docutils messages) of ``path`` rendered as snakemake --report does."""
    from docutils.core import publish_parts
    from jinja2 import Environment, StrictUndefined

    class Snakemake:
        pass

    smk = Snakemake()
    smk.config = config
    text = Environment(undefined=StrictUndefined).from_string(path.read_text()).render(
        snakemake=smk, categories={}, files={})
    messages = io.StringIO()
    body = publish_parts(text, writer="html",
                         settings_overrides={"warning_stream": messages, "report_level": 2,
                                             "halt_level": 5})["body"]
    return body, messages.getvalue()


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("caption", CAPTIONS, ids=[p.stem for p in CAPTIONS])
def test_caption_renders_without_docutils_messages(caption, scene):
    body, messages = render(caption, scene_config(scene))
    assert not messages, f"{caption.name} ({scene}): {messages}"
    assert "system-message" not in body and "problematic" not in body, body
    assert "{{" not in body and "{%" not in body


def test_the_roll_profile_caption_states_the_slip_criterion():
    # |tau| was read as an RST substitution reference (ERROR/3 in the report): it must reach the
    # reader as written, with the configured threshold key
    body, _ = render(REPORT / "fem_roll_profile.rst", scene_config("uniform-feed"))
    assert "|tau|" in body and "fem.output.slip_threshold" in body
