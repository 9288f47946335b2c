"""Sweeps: meshes x techniques x settings x rigs x cameras x sizes, rendered on a Dask cluster.

- :mod:`.spec` reads a sweep file (YAML or JSON) and expands it into items, each with a stable key;
- :mod:`.runner` runs the items on a Dask cluster (a ``LocalCluster`` of process workers by default),
  skips items already done and assembles the results table;
- :mod:`.worker` is what runs on a Dask worker: it owns one render process (:mod:`.render_server`)
  that keeps one :class:`~shadow_addon.render.renderer.Renderer` and its caches for all its items;
- :mod:`.table` and :mod:`.report` write the results table and the Markdown summary with plots.

Dask and YAML are imported only here (inside functions), never by the renderer.  See ``docs/sweeps.md``.
"""
