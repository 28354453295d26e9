"""What the paper reports, to set beside our numbers (section 5, Fig. 2-4, Table 1).

Fig. 2's numbers are the paper's own words ("more than 90%", "near 100%", "more than 70%",
"failed"), kept as the bound or level they state; Reacher's final success is Table 1's 0% column.
"""

from __future__ import annotations

FIG2_FINAL_SUCCESS: dict[tuple[str, str], tuple[float, str]] = {
    ("SparseReacher", "nn1"): (0.96, "Table 1, 0% noise"),
    ("SparseReacher", "nn2"): (0.94, "Table 1, 0% noise"),
    ("SparseDoublePendulum", "nn1"): (0.90, "more than 90%"),
    ("SparseDoublePendulum", "nn2"): (0.90, "more than 90%"),
    ("SparseCartpoleSwingup", "nn2-repeat4"): (1.0, "near 100%, action repeat 4"),
    ("SparseHalfCheetah", "nn1"): (0.70, "more than 70%"),
    ("SparseHalfCheetah", "nn2"): (0.70, "more than 70%"),
    ("SparseHalfCheetah", "nn2-capped"): (0.70, "more than 70%, capped buffer"),
    ("SparseMountainCar", "nn1"): (0.0, "failed"),
    ("SparseMountainCar", "nn2"): (0.0, "failed"),
}

TABLE1_STICKY: dict[tuple[str, float], float] = {
    ("nn1", 0.0): 0.96,
    ("nn1", 0.05): 0.76,
    ("nn1", 0.25): 0.61,
    ("nn1", 0.5): 0.51,
    ("nn2", 0.0): 0.94,
    ("nn2", 0.05): 0.73,
    ("nn2", 0.25): 0.55,
    ("nn2", 0.5): 0.49,
}

FIG4_BEST_RETURN: dict[str, tuple[float, str]] = {
    "DenseHalfCheetah": (450.0, "average return of up to 450"),
}
