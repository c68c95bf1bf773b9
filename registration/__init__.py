"""Registration of the printed mask to the part: fiducials and verniers, the mask artwork and
its writers, the printer calibration sheet."""
