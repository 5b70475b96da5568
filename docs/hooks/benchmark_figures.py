"""mkdocs hook: serve the benchmark figures of ``benchmarks/results/`` inside the site.

mkdocs only serves files under ``docs/``. The pages link the figures where they lie in the
repository, ``../benchmarks/results/NAME.png`` (so the links also work on GitHub and in a
checkout); this hook adds every ``benchmarks/results/*.png`` to the site as
``assets/benchmarks/NAME.png`` and rewrites those links before the page is converted, so that
``mkdocs build --strict`` validates them like any other image.
"""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File

_RESULTS = Path("benchmarks") / "results"
_SITE_DIR = "assets/benchmarks"
_LINK = re.compile(r"\((?:\.\./)+benchmarks/results/([A-Za-z0-9_.-]+\.png)\)")


def _results_dir(config) -> Path:
    return Path(config["config_file_path"]).parent / _RESULTS


def on_files(files, config):
    for png in sorted(_results_dir(config).glob("*.png")):
        files.append(File.generated(config, f"{_SITE_DIR}/{png.name}", abs_src_path=str(png)))
    return files


def on_page_markdown(markdown, page, config, files):
    depth = page.file.src_uri.count("/")
    prefix = "../" * depth
    return _LINK.sub(lambda m: f"({prefix}{_SITE_DIR}/{m.group(1)})", markdown)
