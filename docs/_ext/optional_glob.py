"""``optional-glob-toctree``: a globbing toctree that says so when nothing matches yet.

Sphinx's ``toctree`` with ``:glob:`` warns when its pattern matches no document, and
the build treats warnings as errors. The design notes are globbed from
``docs/design/`` so that a new note appears without an edit; before the first note
exists this directive renders a sentence instead of the warning. Options are those of
``toctree`` (``:glob:`` is implied).
"""

from __future__ import annotations

from docutils import nodes
from sphinx.directives.other import TocTree
from sphinx.util.matching import patfilter
from sphinx.util.osutil import SEP


class OptionalGlobTocTree(TocTree):
    def run(self) -> list[nodes.Node]:
        self.options["glob"] = True
        here = self.env.docname.rpartition(SEP)[0]
        patterns = [entry.strip() for entry in self.content if entry.strip()]
        found = [
            name
            for pattern in patterns
            for name in patfilter(self.env.found_docs, f"{here}{SEP}{pattern}".lstrip(SEP))
        ]
        if found:
            return super().run()
        # Read this page again when documents are added, as Sphinx does for a glob toctree.
        self.env.glob_toctrees.add(self.env.docname)
        return [nodes.paragraph(text=f"No documents match {', '.join(patterns)} yet.")]


def setup(app):
    app.add_directive("optional-glob-toctree", OptionalGlobTocTree)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
