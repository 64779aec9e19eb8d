# Use outlinebake's closed-polyhedron lint from another repository's
# .pre-commit-config.yaml:
#
#   - repo: https://github.com/outlinebake/outlinebake
#     rev: v0.1.0
#     hooks:
#       - id: outlinebake-check
- id: outlinebake-check
  name: outlinebake check (closed meshes for OdSSAO)
  description: Fails when a mesh is not a closed, consistently oriented polyhedron.
  entry: outlinebake check
  language: python
  types_or: [file]
  files: \.(glb|gltf|obj|ply|stl|off|usd|usda|usdc|usdz)$
  exclude: \.outline\.
  require_serial: false
