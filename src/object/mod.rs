//! Objects: meshes, signed distance, surface samples, convex pieces.
