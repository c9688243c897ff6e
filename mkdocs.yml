# The documentation site: `pip install ".[docs]"`, then `mkdocs serve` (or `mkdocs build --strict`,
# which tests/python/test_docs.py runs). The API page imports the installed sospnp package.
site_name: sospnp
site_description: Certified globally optimal camera pose (PnP) by a 10x10 SOS relaxation
docs_dir: docs
site_dir: build/site
strict: true
use_directory_urls: false
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Using sospnp:
      - Python guide: python.md
      - C++: cpp.md
      - API reference: api.md
      - "Robust estimation: LO-RANSAC": ransac.md
      - Refinement (LM) and covariance: refinement.md
      - Command line: cli.md
      - OpenCV drop-in: opencv.md
      - COLMAP and PoseLib drop-ins: colmap.md
      - A localization loop: localization.md
      - Platforms and SIMD: platforms.md
  - The method:
      - The cost and its quartic: quartic.md
      - Gram matrices and Algorithm 1: gram.md
      - Certificates: certificates.md
      - "Algorithm 2: slices": slices.md
      - Wedges where Algorithm 1 is not tight: wedges.md
      - In front of the camera: in_front.md
      - Multi-camera rigs: rigs.md
      - Points and lines: lines.md
      - A gravity prior: gravity.md
  - Evidence:
      - Guarantees: guarantees.md
      - Benchmarks: benchmarks.md
  - Architecture: architecture.md
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
