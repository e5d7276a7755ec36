"""One QC frame per sample in a single montage for the report."""

from pathlib import Path

import cv2

from cavrheo import plots
from cavrheo.io import open_log, save_figure

log = open_log(snakemake.log[0], "qc_montage")
images, labels = [], []
for sample, folder in zip(snakemake.params.sample_ids, snakemake.input, strict=True):
    pictures = sorted(Path(folder).glob("*.png"))
    if not pictures:
        log.info("%s: no QC image (failed or nothing detected), left out", sample)
        continue
    # The middle QC frame of the growth window shows the bubble best.
    picture = pictures[len(pictures) // 2]
    image = cv2.imread(str(picture), cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        log.warning("%s: QC image %s unreadable, left out of the montage", sample, picture)
        continue
    images.append(image[:, :, 2::-1] if image.ndim == 3 else image)
    labels.append(sample)
save_figure(plots.montage(images, labels), snakemake.output[0])
log.info("montage of %d samples", len(images))
