# The documentation site: `pip install ".[docs]"`, then `mkdocs serve` (live preview)
# or `mkdocs build --strict` (what tests/test_docs_site.py checks, into a temp dir).
# Runnable examples in the pages: python tools/doc_examples.py (see docs/commands.md).
site_name: outlinebake
site_description: Prepare meshes for Outline-dependent SSAO, bake outline side-cars, verify them.
docs_dir: docs
theme:
  name: mkdocs

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The algorithm: algorithm.md
  - Commands: commands.md
  - Bake: bake.md
  - "Real content: the outline ladder": real-content.md
  - Side-car formats: sidecars.md
  - "Rendering: preview and verify": render.md
  - "See it in 3D: HTML report and viewer": viewer.md
  - Rooms and concave corners: rooms.md
  - Benchmarks: bench.md
  - Performance: performance.md
  - Configuration: configuration.md
  - Rules: rules.md
  - JSON report format: json-format.md
  - CI guide: ci.md
  - Formats: formats.md
  - Troubleshooting: troubleshooting.md
  - Architecture: architecture.md

markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code

# Broken links and anchors between pages are warnings, so `--strict` fails on them.
validation:
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
