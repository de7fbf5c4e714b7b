"""Regenerate the generated blocks of docs/ (the scene reference) from the code."""
from pathlib import Path

from monolithic_fsi.scene import reference_markdown

path = Path(__file__).parents[1] / "docs" / "scenes.md"
text = path.read_text()
head, rest = text.split("<!-- BEGIN GENERATED REFERENCE -->\n", 1)
tail = rest.split("<!-- END GENERATED REFERENCE -->", 1)[1]
path.write_text(head + "<!-- BEGIN GENERATED REFERENCE -->\n" + reference_markdown() + "<!-- END GENERATED REFERENCE -->" + tail)
print(f"updated {path}")
