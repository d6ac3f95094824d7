"""Write the book's configuration with a source-repository link: with_repository.py URL OUT.

``make book REPOSITORY_URL=https://...`` builds with the file this writes: the
configuration of ``_config.yml`` plus a ``repository`` entry and the buttons
that link each page to its source, its issues and its edit page.
"""
import sys
from pathlib import Path

import yaml

url, out = sys.argv[1], Path(sys.argv[2])
HOSTS = ("github.com", "gitlab.com", "bitbucket.org")
if not url.startswith("https://") or url.split("/")[2] not in HOSTS:
    sys.exit(f"REPOSITORY_URL must be an https:// address on {', '.join(HOSTS)} "
             f"(the book theme links to those), got {url!r}")
root = Path(__file__).resolve().parents[2]
config = yaml.safe_load((root / "_config.yml").read_text(encoding="utf-8"))
# paths that Jupyter Book resolves against the configuration file's folder
ext = config.get("sphinx", {}).get("local_extensions") or {}
for name, path in ext.items():
    ext[name] = str((root / path).resolve())
config["repository"] = {"url": url, "path_to_book": "", "branch": "main"}
config.setdefault("html", {}).update(use_repository_button=True, use_issues_button=True,
                                     use_edit_page_button=True)
out.parent.mkdir(parents=True, exist_ok=True)
tmp = out.with_suffix(".tmp")
tmp.write_text(yaml.safe_dump(config, sort_keys=False, allow_unicode=True), encoding="utf-8")
tmp.replace(out)
print(out)
