# cavrheo: needle-induced cavitation rheology, from movies and pressure logs to
# Pc, Gc, growth laws, AR turns, Rayleigh-Plesset and finite-element stresses.
#
# Stages (one rules file each, in the order data flows):
#   demo          the embedded demo dataset (only when no data_dir is given)
#   segment       movies -> bubble outlines, ellipse fits, R_eff/AR per frame
#   pressure      Arduino logs -> calibrated pressure, Pc, collapse
#   align         pressure clock <-> movie clock, initiation time
#   kinetics      growth-law fit, AR turn, GVG minimum
#   summary       per-sample scalars: Gc, lengths, Deborah number, R_min
#   mechanics     material fits, RP terms, FE wall stresses, verification
#   rheometry     E_nic from Pc; eta (and mu) from the pressure balance; sphericity
#   tables        samples.csv, qc.csv, tables 3 and 4
#   figures       figures and QC montage for the report
#   qc            QC overlay movies (growth window, outline, ellipse, quality)


configfile: "config/config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/demo.smk"
include: "workflow/rules/segment.smk"
include: "workflow/rules/pressure.smk"
include: "workflow/rules/align.smk"
include: "workflow/rules/kinetics.smk"
include: "workflow/rules/summary.smk"
include: "workflow/rules/mechanics.smk"
include: "workflow/rules/rheometry.smk"
include: "workflow/rules/tables.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/qc.smk"


rule all:
    default_target: True
    input:
        final_outputs(),
