"""The Viser lab: the stage and its tableaux, meshes, colours and the GUI panels."""
