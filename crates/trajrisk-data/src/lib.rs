//! highD and NGSIM readers, smoothing, windows, neighbour slots, features, splits, cache.
