"""The frequency domain: assembly of the matrices, the direct frequency solve (the ground truth), modes, FRF results, ground-noise budgets."""
