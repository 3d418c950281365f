"""Sphinx helpers for the book's API reference (book/reference/).

The reference pages use ``automodule`` with ``:members:``, so that they follow each
module's ``__all__`` without edits. What is added to autodoc here:

* **Re-exports.** A package (``cdprlib``, ``cdprlib.symbolic``) or module whose
  ``__all__`` lists names defined in another public module would document them a second
  time. Here each function and class is documented once, where it is defined (its
  ``__module__``), and the module that re-exports it gets a table of those names
  linking there ("Also exported here"). Names defined in a private module (``_lm``)
  stay documented where they are exported.
* **References to re-exported names.** ``:func:`cdprlib.calibrate``` (or
  ``:func:`load_robot``` in the package docstring) names no documented object: such a
  reference is resolved to the object's own location, ``cdprlib.calibration.calibrate``.
  Only names under ``cdprlib`` are looked at; every other unresolved reference is left
  to Sphinx (and fails the nitpicky build).
* **Every listed name.** A constant of ``__all__`` is documented even without a doc
  comment (``#:``), with its value; the names of a module come under a heading of their
  own ("Public names"), after its docstring; "Bases: object" is left out.
* **Packages.** ``:submodules:`` on the ``automodule`` of a package documents each of
  its public submodules too (recursively), so that a module split into a package needs
  no new entry in the pages.
* **No module left out.** Every public module of the package (no ``_`` in its dotted
  name) must be documented by some page: the build warns about any that is not, so a
  new or moved module cannot silently miss the reference.
* **The command line.** The ``cdpr-help`` directive prints the ``--help`` text of the
  ``cdpr`` command and of each of its subcommands, from ``cdprlib.cli.build_parser``.

Two configuration values (book/_config.yml, ``sphinx: config:``):

* ``cdprlib_plain_modules``: modules (exact dotted names; a package's submodules are
  listed one by one) whose docstrings do not render cleanly yet. Their
  objects are still documented (listed, with a link target), but each docstring is
  shown as plain text and each signature without its annotations, so that they cause
  no warning. Delete a module from the list once its docstrings render.
* ``nitpick_ignore`` may be written in YAML as a list of ``[type, target]`` pairs: they
  are made tuples here (Sphinx compares tuples).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import pkgutil
import re
import sys

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.ext.autodoc import ALL, ClassDocumenter, ModuleDocumenter, bool_option
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective
from sphinx.util.inspect import stringify_signature

# numpydoc's marker of a docstring it has processed: it leaves such a docstring alone.
from numpydoc.numpydoc import DEDUPLICATION_TAG

PACKAGE = "cdprlib"
logger = logging.getLogger(__name__)


def _is_public_module(name: str) -> bool:
    return not any(part.startswith("_") for part in name.split("."))


def _defined_elsewhere(obj, modname: str) -> str | None:
    """The public module that defines ``obj`` when it is not ``modname``, else None."""
    if not (inspect.isclass(obj) or inspect.isroutine(obj)):
        return None  # constants carry no __module__: documented where they are listed
    home = getattr(obj, "__module__", None)
    if not isinstance(home, str) or home == modname or not _is_public_module(home):
        return None
    if not home.startswith(PACKAGE + "."):
        return None
    return home


class ReexportingModuleDocumenter(ModuleDocumenter):
    """``automodule`` that documents each object once, where it is defined.

    Option ``:submodules:`` (for a package): each public submodule is documented after
    the package's own names, in a section of its own, with the same options.
    """

    option_spec = dict(ModuleDocumenter.option_spec, submodules=bool_option)

    def get_object_members(self, want_all):
        check_module, members = super().get_object_members(want_all)
        self._reexports = []
        if want_all and self.__all__ is not None and not self.options.get("imported-members"):
            for member in members:
                if getattr(member, "skipped", False):
                    continue
                home = _defined_elsewhere(member.object, self.modname)
                if home is not None:
                    member.skipped = True
                    self._reexports.append((home, member.object.__qualname__, member.object))
        return check_module, members

    def filter_members(self, members, want_all):
        # Every name the module exports, with a docstring or not (the classes' own
        # members stay filtered as usual: the options are restored before they are read).
        saved = self.options.get("undoc-members")
        self.options["undoc-members"] = True
        try:
            kept = super().filter_members(members, want_all)
        finally:
            self.options["undoc-members"] = saved
        # autodoc documents a module's constant only when it has a doc comment (#:);
        # one that __all__ lists is documented all the same (its value, no text).
        listed = set(self.__all__ or ())
        return [
            (name, member, isattr or (name in listed and _is_data(member)))
            for name, member, isattr in kept
        ]

    def add_content(self, more_content):
        super().add_content(more_content)
        if self.options.get("members"):
            # A heading of its own for the names: a module docstring may end with a
            # section (References, ...), which would otherwise hold them.
            source = self.get_sourcename()
            for line in ("", "Public names", "------------", ""):
                self.add_line(line, source)

    def document_members(self, all_members=False):
        super().document_members(all_members)
        self._add_reexport_tables()
        if self.options.get("submodules"):
            self._add_submodules()

    def _add_submodules(self):
        path = getattr(self.object, "__path__", None)
        if path is None:
            return  # a plain module: nothing below it
        source = self.get_sourcename()
        for info in sorted(pkgutil.iter_modules(path), key=lambda i: i.name):
            name = f"{self.modname}.{info.name}"
            if not _is_public_module(name):
                continue
            title = f"``{name}``"
            lines = ["", title, "-" * len(title), "", f".. automodule:: {name}"]
            for option in ("members", "special-members", "submodules"):
                value = self.options.get(option)
                if value is ALL or value is True:
                    lines.append(f"   :{option}:")
                elif value:
                    lines.append(f"   :{option}: {', '.join(value)}")
            lines.append("")
            for line in lines:
                self.add_line(line, source)

    def _add_reexport_tables(self):
        reexports = getattr(self, "_reexports", [])
        if not reexports:
            return
        by_home: dict[str, list[tuple[str, object]]] = {}
        for home, name, obj in reexports:
            by_home.setdefault(home, []).append((name, obj))
        plain = set(self.env.config.cdprlib_plain_modules or ())
        lines = [
            "",
            ".. rubric:: Also exported here",
            "",
            f"``from {self.modname} import NAME`` works for each of these names, documented in",
            "the module that defines it.",
            "",
        ]
        for home, items in by_home.items():
            # The summaries are docstring text of `home`: read them in its context.
            lines += [f".. currentmodule:: {home}", "", f"From :mod:`{home}`:", ""]
            lines += [".. list-table::", "   :widths: 35 65", "   :class: autosummary", ""]
            for name, obj in items:
                summary = _summary(obj, escape=home in plain)
                lines += [f"   * - :py:obj:`~{home}.{name}`", f"     - {summary}"]
            lines += [""]
        lines += [f".. currentmodule:: {self.modname}", ""]
        source = self.get_sourcename()
        for line in lines:
            self.add_line(line, source)


_RST_SPECIAL = re.compile(r"([\\`*_|:\[\]<>])")


def _escape(text: str) -> str:
    return _RST_SPECIAL.sub(r"\\\1", text)


def _summary(obj, escape: bool) -> str:
    """The first paragraph of ``obj``'s docstring, on one line."""
    doc = inspect.getdoc(obj) or ""
    paragraph = doc.strip().split("\n\n", 1)[0]
    text = " ".join(line.strip() for line in paragraph.splitlines())
    return _escape(text) if escape else text


class ClassDocumenterWithoutObjectBase(ClassDocumenter):
    """``autoclass`` that shows "Bases: ..." only for a class with a base besides ``object``."""

    def add_directive_header(self, sig):
        show = self.options.get("show-inheritance")
        if show and getattr(self.object, "__bases__", None) == (object,):
            self.options["show-inheritance"] = False  # the options are shared: restore them
            try:
                super().add_directive_header(sig)
            finally:
                self.options["show-inheritance"] = show
        else:
            super().add_directive_header(sig)


def _is_data(obj) -> bool:
    return not (inspect.isclass(obj) or inspect.isroutine(obj) or inspect.ismodule(obj))


def drop_type_docstring(app, what, name, obj, options, lines):
    """``autodoc-process-docstring``: a constant without a doc comment gets no text.

    (autodoc falls back on ``obj.__doc__``, which for a tuple or a str is the docstring
    of its type.)
    """
    if what not in ("data", "attribute") or not lines:
        return
    type_doc = getattr(type(obj), "__doc__", None)
    if isinstance(type_doc, str) and _squash(lines) == _squash(type_doc.splitlines()):
        lines[:] = []


def _squash(lines) -> list[str]:
    return [line.strip() for line in lines if line.strip()]


def _canonical(target: str) -> str | None:
    """``cdprlib.X`` re-exported from elsewhere -> where X is defined, else None."""
    if not target.startswith(PACKAGE + "."):
        return None
    parts = target.split(".")
    for i in range(len(parts) - 1, 0, -1):
        modname = ".".join(parts[:i])
        try:
            obj = importlib.import_module(modname)
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        home = getattr(obj, "__module__", None)
        qualname = getattr(obj, "__qualname__", None)
        if not (isinstance(home, str) and isinstance(qualname, str)):
            return None
        canonical = f"{home}.{qualname}"
        return canonical if canonical != target else None
    return None


def resolve_reexport(app, env, node, contnode):
    """``missing-reference``: resolve a re-exported ``cdprlib`` name to its definition."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"]
    candidates = [target]
    module = node.get("py:module")
    if module:
        candidates.append(f"{module}.{target}")
    domain = env.get_domain("py")
    for candidate in candidates:
        canonical = _canonical(candidate)
        if canonical is None:
            continue
        found = domain.resolve_xref(
            env, node["refdoc"], app.builder, node["reftype"], canonical, node, contnode
        )
        if found is not None:
            return found
    return None


def _plain_module(app, name: str, what: str) -> bool:
    """Whether the object ``name`` belongs to a module of ``cdprlib_plain_modules``."""
    plain = set(app.config.cdprlib_plain_modules or ())
    if what == "module":
        return name in plain
    parts = name.split(".")
    for i in range(len(parts) - 1, 0, -1):
        modname = ".".join(parts[:i])
        if modname in sys.modules:
            return modname in plain
    return False


def plain_docstring(app, what, name, obj, options, lines):
    """``autodoc-process-docstring`` (before numpydoc): plain text for plain modules.

    The first paragraph (the summary) becomes text with every markup character escaped,
    the rest a literal block.
    """
    if not lines or not _plain_module(app, name, what):
        return
    end = next((i for i, line in enumerate(lines) if not line.strip()), len(lines))
    summary = [_escape(line.strip()) for line in lines[:end]]
    rest = lines[end:]
    while rest and not rest[0].strip():
        rest = rest[1:]
    new = []
    if what == "module":
        new += ["*This module's docstrings are shown as plain text until they render cleanly.*", ""]
    new += summary + [""]
    if rest:
        new += [".. code-block:: text", ""]
        new += [f"    {line}" if line.strip() else "" for line in rest] + [""]
    # numpydoc leaves a docstring alone once it carries numpydoc's own marker.
    lines[:] = new + ["..", DEDUPLICATION_TAG]


def plain_signature(app, what, name, obj, options, signature, return_annotation):
    """``autodoc-process-signature`` (before numpydoc): no annotations for plain modules."""
    if signature is None or not _plain_module(app, name, what):
        return None
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    if what == "method":  # autodoc shows methods without self / cls
        params = list(sig.parameters.values())
        if params and params[0].name in ("self", "cls"):
            sig = sig.replace(parameters=params[1:])
    return stringify_signature(sig, show_annotation=False, show_return_annotation=False), None


def tuple_nitpick_ignore(app, config):
    """``config-inited``: YAML gives lists, Sphinx compares ``(type, target)`` tuples."""
    config.nitpick_ignore = [tuple(entry) for entry in config.nitpick_ignore]


def public_modules(package: str = PACKAGE) -> list[str]:
    """The package and its public modules, imported or not (``__main__`` is not one)."""
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, prefix=package + "."):
        if _is_public_module(info.name):
            names.append(info.name)
    return sorted(names)


def check_every_module_documented(app, env):
    """``env-check-consistency``: warn about each public module no page documents."""
    documented = set(env.get_domain("py").modules)
    for name in public_modules():
        if name not in documented:
            logger.warning(
                "module %s is not in the API reference: add an automodule for it to a page "
                "of book/reference/", name, type="cdprlib", subtype="reference")


class CdprHelp(SphinxDirective):
    """The ``--help`` text of the ``cdpr`` command and of each subcommand.

    Usage: ``.. cdpr-help::`` (options: ``:width:`` columns, default 80).
    """

    has_content = False
    option_spec = {"width": directives.positive_int}

    def run(self):
        from cdprlib.cli import build_parser

        width = self.options.get("width", 80)
        saved = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = str(width)  # argparse wraps to the terminal's width
        try:
            parser = build_parser()
            result = [self._block(parser.prog, parser.format_help())]
            for action in parser._actions:
                if isinstance(action, argparse._SubParsersAction):
                    for name, sub in action.choices.items():
                        result.append(self._block(f"{parser.prog} {name}", sub.format_help()))
        finally:
            if saved is None:
                del os.environ["COLUMNS"]
            else:
                os.environ["COLUMNS"] = saved
        return [node for pair in result for node in pair]

    def _block(self, title: str, text: str):
        rubric = nodes.rubric(text=title)
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return rubric, block


def setup(app):
    app.setup_extension("sphinx.ext.autodoc")
    app.add_config_value("cdprlib_plain_modules", [], "env", [list, type(None)])
    app.add_autodocumenter(ReexportingModuleDocumenter, override=True)
    app.add_autodocumenter(ClassDocumenterWithoutObjectBase, override=True)
    app.connect("config-inited", tuple_nitpick_ignore)
    # before numpydoc's handlers (priority 500): numpydoc must not reformat plain text
    app.connect("autodoc-process-docstring", drop_type_docstring, priority=390)
    app.connect("autodoc-process-docstring", plain_docstring, priority=400)
    app.connect("autodoc-process-signature", plain_signature, priority=400)
    app.connect("missing-reference", resolve_reexport)
    app.connect("env-check-consistency", check_every_module_documented)
    app.add_directive("cdpr-help", CdprHelp)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
