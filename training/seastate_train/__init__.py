"""Training recipe of the seastate sea-state estimator (reference thesis section 7.3).

Reads a `seastate dataset` Parquet table, trains one multi-head 1-D CNN on the IMU
accelerations of CO (Hs, Tp, 12-sector direction and a continuous sin/cos direction), and
exports it as one ONNX file with the normalisation inside the graph and the model's
provenance in its metadata.
"""

RECIPE_VERSION = "1"
