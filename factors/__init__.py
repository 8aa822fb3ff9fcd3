"""airtwin GTSAM factors: the measurement rows (error and Jacobians) of the Pitot, vanes, digital twin
(force and moment), barometer, GPS and magnetometer, each written once; the standalone factors and the
smoother's stacked keyframe factor (factors.keyframe) are both built from them. factors.custom makes
Python factors safe. Importing this package does not import GTSAM."""

#: robust kernels for the air-data rows: name -> gtsam.noiseModel.mEstimator class name
ROBUST_KERNELS = {"huber": "Huber", "cauchy": "Cauchy", "tukey": "Tukey", "gemanmcclure": "GemanMcClure",
                  "dcs": "DCS", "welsch": "Welsch"}
