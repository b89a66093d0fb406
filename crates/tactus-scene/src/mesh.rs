//! Triangle mesh files (OBJ, STL) to `TriMesh`. (Being written.)
