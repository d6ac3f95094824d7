"""Sphinx additions of the book: bibliography labels in the author-year form of its citations.

The text cites with sphinxcontrib-bibtex's author-year style ("Calinon et al.
[2012]"); the bibliography lists each work under the same label ("Calinon et
al., 2012") instead of pybtex's alphabetic key ("CLA+12").
"""
from __future__ import annotations

from pybtex.plugin import register_plugin
from pybtex.style.formatting.unsrt import Style as UnsrtStyle
from pybtex.style.labels import BaseLabelStyle


def _surname(person) -> str:
    return " ".join(person.prelast_names + person.last_names).replace("{", "").replace("}", "")


class AuthorYearLabels(BaseLabelStyle):
    """"Surname, 2012", "Surname and Other, 2012", "Surname et al., 2012"."""

    def format_labels(self, sorted_entries):
        for entry in sorted_entries:
            people = entry.persons.get("author") or entry.persons.get("editor") or []
            names = [_surname(p) for p in people]
            if not names:
                who = entry.fields.get("organization", entry.key)
            elif len(names) == 1:
                who = names[0]
            elif len(names) == 2:
                who = f"{names[0]} and {names[1]}"
            else:
                who = f"{names[0]} et al."
            yield f"{who}, {entry.fields.get('year', 'n.d.')}"


class AuthorYearStyle(UnsrtStyle):
    """pybtex's unsrt entries, sorted by author and year, labelled author-year."""

    default_label_style = "lfdtext_authoryear"
    default_sorting_style = "author_year_title"


def setup(app):
    register_plugin("pybtex.style.labels", "lfdtext_authoryear", AuthorYearLabels)
    register_plugin("pybtex.style.formatting", "lfdtext", AuthorYearStyle)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
