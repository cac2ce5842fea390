"""Scene editing from the field (the third seed system): coloured meshes by marching cubes over the
density (:mod:`nerase.edit.mesh`). Pure functions on fields and arrays."""
