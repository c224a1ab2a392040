#!/usr/bin/env bash
# The candidates table of paper/beyond (issue 18, section 3); run from the repository root.
set -euo pipefail
# The baseline is the paper/run of commit 05b96a7, made by the same earlier code as the
# candidates (paper/run has since been rerun by newer code), taken out of git into a temporary
# folder, so that the baseline and the candidates come from the same code. Paired by mission,
# non-inferiority margins 3 and 2 points, Holm over the table (safeswarm.analysis.candidates).
baseline="$(mktemp -d)"
trap 'rm -rf "$baseline"' EXIT
git archive 05b96a7 paper/run | tar -x -C "$baseline"
safeswarm candidates --baseline "$baseline/paper/run:lisic=LISIC" \
  --candidate paper/beyond/gated:gated_rho3=gated \
  --candidate paper/beyond/lisic_rho3:lisic_thrustfull_rho3=lisic_rho3_600 \
  --candidate paper/beyond/lisic_rho:lisic_thrustfull_rho3=lisic_rho3 \
  --candidate paper/beyond/lisic_rho:lisic_thrustfull_rho6=lisic_rho6 \
  --candidate paper/optimising/run:cbf=cbf \
  --candidate paper/optimising/run:mpc=mpc \
  --candidate paper/beyond/probes/lisic_tangent:lisic_thrustfull_performancetangent_rho3=tangent_rho3 \
  --candidate paper/beyond/probes/lisic_tangent:lisic_thrustfull_performancetangent_rho6=tangent_rho6 \
  --candidate paper/beyond/probes/cbf_margin_edges:cbf_connectivity_margin2000_edgesmst=cbf_margin2000 \
  --candidate paper/beyond/probes/cbf_margin_edges:cbf_connectivity_margin500_edgesall=cbf_all_links \
  --candidate paper/beyond/probes/cbf_drift:cbf_drift_gain1=cbf_drift1 \
  --candidate paper/beyond/probes/cbf_gamma:cbf_gamma0.2=cbf_gamma0.2 \
  --candidate paper/beyond/probes/gated_both:gated_rho1=gated_rho1 \
  --candidate paper/beyond/gated_600:gated_rho3=gated_600 \
  --out paper/beyond/candidates
