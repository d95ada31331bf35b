"""The Viser lab: the shared hub (``view``), one view per browser tab (``client``), its
stage (``stage``), what the stage shows (``tableaux``), the meshes (``meshes``), colours
and legend (``style``), and the GUI panels, one module per tab (``gui/``). It imports
nothing of ``app`` but :mod:`app.lab`."""
