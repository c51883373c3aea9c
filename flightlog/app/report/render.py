"""Render a report context (:func:`flightlog.app.report.context.build_context`) to one HTML page.

Templates are package data of the ``templates`` package, loaded through
``importlib.resources`` so an installed wheel finds them wherever the current folder is.
Autoescaping is on for everything and undefined names raise (``StrictUndefined``).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import jinja2

from flightlog.app import numfmt
from flightlog.app.report.payload import script_markup
from flightlog.app.report.templatecache import bytecode_cache

TEMPLATE_PACKAGE = "flightlog.templates"
PAGE = "report.html"
SCRIPT = "report.js"


class _PackageLoader(jinja2.BaseLoader):
    """Load templates from the files of a Python package (importlib.resources)."""

    def __init__(self, package: str):
        self.package = package

    def get_source(self, environment, template):
        node = resources.files(self.package)
        for part in template.split("/"):
            if part in ("", ".", ".."):
                raise jinja2.TemplateNotFound(template)
            node = node / part
        if not node.is_file():
            raise jinja2.TemplateNotFound(template)
        source = node.read_text(encoding="utf-8")
        return source, None, lambda: True


def _num_filter(value, digits: int | None = None) -> str:
    """``{{ x | num }}`` 4 significant digits; ``{{ x | num(1) }}`` one decimal (fixed)."""
    if digits is None:
        return numfmt.number(value)
    return numfmt.fixed(value, digits) if digits <= 3 else numfmt.number(value, digits)


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """The report's jinja2 environment (autoescape on, StrictUndefined, package loader; compiled
    templates kept in this user's cache, :mod:`~flightlog.app.report.templatecache`)."""
    env = jinja2.Environment(
        loader=_PackageLoader(TEMPLATE_PACKAGE),
        bytecode_cache=bytecode_cache(),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["num"] = _num_filter
    env.filters["pct"] = numfmt.percent
    env.filters["short"] = numfmt.short
    env.filters["raw"] = numfmt.exact
    return env


@lru_cache(maxsize=1)
def page_script() -> str:
    """The page's own JavaScript (``templates/report.js``), safe inside a ``<script>`` element."""
    return script_markup((resources.files(TEMPLATE_PACKAGE) / SCRIPT).read_text(encoding="utf-8"))


def render(context: dict) -> str:
    """The report page for ``context`` as one self-contained HTML string."""
    return environment().get_template(PAGE).render(**context, script=page_script())
