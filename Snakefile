# cavrheo: needle-induced cavitation rheology, from movies and pressure logs to
# Pc, Gc, growth laws, AR turns, Rayleigh-Plesset and finite-element stresses.
#
# Rules files, in the order data flows. Per sample, four jobs (segment, dynamics,
# summary, qc_movie; two of them run several stages): a long sheet plans in seconds.
#   demo          the embedded demo dataset (only when no data_dir is given)
#   segment       movies -> bubble outlines, ellipse fits, R_eff/AR per frame
#   dynamics      one job, four stages: Arduino logs -> calibrated pressure, Pc,
#                 collapse; pressure clock <-> movie clock, initiation time;
#                 growth-law fit, AR turn, GVG minimum; RP terms, FE wall stresses
#   mechanics     material fits (Tables 1, 2), verification of the FE hierarchy
#   summary       one job, two stages: per-sample scalars (Gc, lengths, Deborah
#                 number, R_min); rheometry (E_nic from Pc, eta and mu from the
#                 pressure balance, sphericity)
#   rheometry     the rheometry figures across samples
#   tables        samples.csv, qc.csv, tables 3 and 4
#   figures       figures and QC montage for the report
#   qc            QC overlay movies (growth window, outline, ellipse, quality)


configfile: "config/config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/demo.smk"
include: "workflow/rules/segment.smk"
include: "workflow/rules/dynamics.smk"
include: "workflow/rules/mechanics.smk"
include: "workflow/rules/summary.smk"
include: "workflow/rules/rheometry.smk"
include: "workflow/rules/tables.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/qc.smk"


rule all:
    default_target: True
    input:
        final_outputs(),
