// hhra design-review report. Rendered by `cargo xtask report`, which computes the study
// through the library, builds the tables from its results with polars (CSV for this
// template, Parquet for everyone else) and draws the figures, then runs
//   typst compile --root / --ignore-system-fonts --font-path assets/fonts ...
// Inputs (typst --input): tables, figures (directories), params, hash, version, date, paper,
// review ("true" puts the design review first), review_file, baseline, global ("true" adds
// the global sensitivity section after the review), calibration ("true" puts the
// calibration to the rig before the review), calibration_file.

#let inp = sys.inputs
#let tables = inp.at("tables", default: "/tmp/hhra-tables")
#let figures = inp.at("figures", default: "/tmp/hhra-figures")
#let is-paper = inp.at("paper", default: "true") == "true"
#let has-review = inp.at("review", default: "false") == "true"
#let has-global = inp.at("global", default: "false") == "true"
#let has-frequency = inp.at("frequency", default: "false") == "true"
#let has-calibration = inp.at("calibration", default: "false") == "true"
#let baseline = inp.at("baseline", default: "")

#set document(title: "hhra design review", author: "hhra " + inp.at("version", default: "?"))
#set page(paper: "a4", margin: (x: 1.7cm, y: 1.8cm), numbering: "1",
  footer: context [
    #set text(size: 7.5pt, fill: luma(110))
    hhra #inp.at("version", default: "?") · #inp.at("params", default: "?") · #h(1fr) #counter(page).display()
  ])
#set text(font: "DejaVu Sans", size: 9pt, lang: "en")
#set par(justify: true, leading: 0.6em)
#set heading(numbering: "1.1")
#show heading: set text(weight: "bold")
#show heading.where(level: 1): it => { pagebreak(weak: true); v(0.3em); text(size: 14pt, it) ; v(0.3em) }

// A table from a CSV file written by the xtask: the first row is the header. The template
// states no conclusion of its own: every sentence about the results comes from a table.
#let csv-table(name, size: 7.5pt, widths: auto, left: (0,)) = {
  let rows = csv(tables + "/" + name + ".csv")
  let header = rows.at(0)
  let body = rows.slice(1)
  set text(size: size)
  set par(justify: false)
  table(
    columns: if widths == auto { header.len() } else { widths },
    stroke: (x, y) => if y == 0 { (bottom: 0.7pt) } else { (bottom: 0.2pt + luma(200)) },
    fill: (x, y) => if y == 0 { luma(235) } else if calc.odd(y) { luma(250) } else { none },
    align: (x, y) => if x in left { start } else { end },
    inset: (x: 4pt, y: 2.6pt),
    table.header(..header.map(h => strong(h))),
    ..body.flatten(),
  )
}

// A table whose cells are coloured by what they say: verdicts (pass, undecided, at risk, fail) or
// which propagation holds (first, second, MC only); `coloured` lists the columns to colour.
#let cell-colour(s) = if s.starts-with("fail") { rgb("#f2a7a7") } else if s.starts-with("at risk") { rgb("#f9dc8c") } else if s.starts-with("pass") { rgb("#bfe3b8") } else if s.starts-with("undecided") { rgb("#dcd0ec") } else if s.starts-with("first") { rgb("#bfe3b8") } else if s.starts-with("second") { rgb("#c4dcf2") } else if s.starts-with("MC only") { rgb("#f9dc8c") } else { none }
#let coloured-table(name, size: 7.5pt, coloured: auto, left: (0,)) = {
  let rows = csv(tables + "/" + name + ".csv")
  let header = rows.at(0)
  let body = rows.slice(1)
  let paint = if coloured == auto { range(1, header.len()) } else { coloured }
  set text(size: size)
  set par(justify: false)
  table(
    columns: header.len(),
    stroke: (x, y) => if y == 0 { (bottom: 0.7pt) } else { (bottom: 0.2pt + luma(200)) },
    fill: (x, y) => if y == 0 { luma(235) } else if x in paint { cell-colour(body.at(y - 1).at(x)) } else { none },
    align: (x, y) => if x in left { start } else { end },
    inset: (x: 4pt, y: 3pt),
    table.header(..header.map(h => strong(h))),
    // " | " in a cell breaks its line (the verdict above its yield)
    ..body.flatten().map(c => c.split(" | ").join(linebreak())),
  )
}

#let fig(name, caption, width: 100%) = figure(
  image(figures + "/" + name + ".svg", width: width),
  caption: caption,
)

// ---------------------------------------------------------------- title page
#align(center)[
  #v(3.5cm)
  #text(size: 22pt, weight: "bold")[Design review:\ valve-controlled helical hydraulic rotary actuator]
  #v(0.8cm)
  #text(size: 12pt)[Step response, parameter sensitivities (first and second order)\ and their verification under the nine operating conditions of Zhang et al.]
  #v(2cm)
  #table(columns: 2, stroke: none, align: (right, left), inset: 4pt,
    [parameter file:], [#raw(inp.at("params", default: "?"))],
    [content hash (FNV-1a 64):], [#raw(inp.at("hash", default: "?"))],
    [hhra version:], [#inp.at("version", default: "?")],
    [date:], [#inp.at("date", default: "?")],
    ..if has-calibration { ([calibration file:], [#raw(inp.at("calibration_file", default: "?"))]) },
    ..if has-review { ([review file:], [#raw(inp.at("review_file", default: "?"))]) },
    ..if baseline != "" { ([baseline design:], [#raw(baseline)]) },
  )
  #v(1fr)
  #text(size: 8pt, fill: luma(90))[Model: eqs. (1)-(19) of Zhang et al., "Modeling and Parameter Sensitivity Analysis of Valve-Controlled Helical Hydraulic Rotary Actuator System", as fixed by hhra's MODEL.md. Every number in this report is computed by hhra from the parameter file above.]
]
#pagebreak()

// ---------------------------------------------------------------- the calibration
#if has-calibration [
= Calibration to the rig: what the recorded responses pin down

Recorded step responses pin down the parameters no drawing gives. The calibration file names the parameters to estimate and the experiments (a Table 2 condition and its recorded columns, each with its noise σ). The estimates minimise the weighted sum of squares over every recorded value, in ln α within the bounds (Levenberg–Marquardt, the Jacobian from the model's exact trajectory sensitivities at the sample times). At the optimum: the covariance $(J^T W J)^(-1)$ and its Wald intervals; the profile likelihood of each parameter (the others re-optimised) and its interval where $Delta chi^2 < 3.84$, or the side where it does not close; what the data can tell apart, from the singular values of the scaled sensitivities of all 23 parameters; the validation experiments, predicted and never fitted, with a first-order band from the covariance. A review file draws from a calibration with `[calibration] from`: the estimates become the nominal values and their covariance the joint uncertainty of the calibrated parameters.

#for row in csv(tables + "/calibration_findings.csv").slice(1) [- #row.at(0)
]

#csv-table("calibration_estimates", size: 7.5pt, left: (0, 1))

#fig("calibration_fit", [Measured (grey) against the fitted model (blue) for each fitted experiment, and each validation experiment (measured, grey) against its prediction (vermillion) with the first-order band of $plus.minus 2 sigma$ from the estimates' covariance.])

#if csv(tables + "/calibration_validation.csv").len() > 1 [
*The validation.* Each validation column's residual against the prediction; normalised by $sqrt(sigma^2 + sigma_"pred"^2)$ its RMS is 1 and 95% of it lies within $plus.minus 2 sigma$ where the model and the noise are as the fit says.

#csv-table("calibration_validation", size: 7.5pt, left: (0, 1, 5))
]

#fig("calibration_residuals", [The residuals over time, normalised by σ, and their autocorrelation against the 95% band of white noise.])

#fig("calibration_identifiability", [What the data can tell apart: the singular values of the scaled sensitivity matrix over all 23 parameters against the threshold (below it, exact null directions: products and shared coefficients), and the weakest directions the data still determine.])

#fig("calibration_profiles", [Each fitted parameter's profile likelihood ($Delta chi^2$, the others re-optimised) against the Wald parabola and the 95% level 3.84.])
]

// ---------------------------------------------------------------- the review
#if has-review [
= Design review: does the design meet its requirements?

The review file gives each part's tolerance (its band and distribution) and the limits the step responses must meet under Table 2's nine conditions. Each requirement is judged on the nominal design, its first-order $plus.minus 3 sigma$ band, the re-simulated worst cases (the vertex of the tolerance box the signs of $partial m \/ partial alpha$ choose) and a Monte Carlo of the built designs: *pass* (met, with margin, and the Monte Carlo yield's 95% lower bound reaches the target yield), *at risk* (the nominal meets it but the yield's upper bound is below the target, or the $3 sigma$ band or a worst case crosses the limit), *fail* (the nominal misses it), *undecided* (nothing crosses, but the yield's interval holds the target: the samples cannot tell pass from at risk; the cell says how many samples would, at the observed rate). A sample that fails to solve counts as missing the limit; the details give each requirement's samples and failures. Rows name the file's requirement for every condition (a per-condition override shows in the details); cells give the verdict and the Monte Carlo yield; #sym.ast marks a metric without a derivative there (judged on the nominal and the samples).

#for row in csv(tables + "/review_findings.csv").slice(1) [- #row.at(0)
]

#coloured-table("review_verdicts", size: 7pt)

*Which tolerance to tighten.* At each metric's critical condition (its worst verdict, then its smallest margin in σ), the tolerance with the largest share of the first-order variance, and the metric's σ with that tolerance halved:

#csv-table("review_tighten", size: 7.5pt, left: (0, 2, 3))

== Tolerance bands of the response

#fig("review_bands_0Nm", [φ#sub[2] under the tolerances at no load: nominal, first order $plus.minus 3 sigma$, second order's mean $plus.minus 3 sigma$ (from the Hessian), Monte Carlo's 1-99% envelope (a 98% interval, narrower than $plus.minus 3 sigma$ by design); below, relative to the nominal response.])
#fig("review_bands_100Nm", [The same at 100 N·m.])
#fig("review_bands_200Nm", [The same at 200 N·m.])

== What moves each metric

#fig("review_tornado", [First-order change of each metric for one σ of each tolerance, at the metric's critical condition; the label is the tolerance's share of the metric's variance.])

== Each requirement in detail

Nominal value, margin to the limit, the first-order $plus.minus 3 sigma$ band, the re-simulated worst cases, Monte Carlo's 1-99% range and its yield with a 95% Wilson interval.

#coloured-table("review_details", size: 6.4pt, coloured: (10,), left: (0,))

== How far the local picture holds

Which propagation agrees with Monte Carlo, per metric and condition: *first* order when its σ is within 10% of Monte Carlo's (or inside Monte Carlo's 95% interval) and its mean as close; else *second* order when within 3%; else only Monte Carlo (*MC only*), as also where the metric has no derivative. In parentheses, first order's σ against Monte Carlo's.

#coloured-table("review_validity", size: 6.2pt)

#if baseline != "" [
== Against the baseline design

The baseline (#raw(baseline)) reviewed with the same file and the same Monte Carlo samples:

#csv-table("review_comparison", size: 6.3pt, left: (0, 9))
]
]

// ---------------------------------------------------------------- global sensitivity
#if has-global [
= Global sensitivity: does the local picture hold over the tolerance box?

The review's bands and tornado charts are derivatives at the nominal design. Over the review file's whole tolerance box the variance-based (Sobol) indices say what each tolerance explains: $S_1$ the share of the variance it explains alone, $S_T$ the share it takes part in, interactions included, for single parameters and for the groups that act together (the valve-loop gain $K_d K_"axv" K_p$, each helical pair's $S_i, Psi_i, d_i$). Where the response is linear in the parameters, $S_1 = S_T$ = the first-order share and $Sigma S_1 = 1$; $S_T - S_1$ is what a tolerance does only together with others. They are computed at the largest step of each load (conditions 3, 6 and 9), with SALib's estimators (checked against SALib on the same numbers in CI).

#for row in csv(tables + "/global_findings.csv").slice(1) [- #row.at(0)
]

#fig("global_sobol", [Sobol indices of φ#sub[2] over time, a column per load: the first-order indices of the leading tolerances stacked (the white above the stack is what only interactions explain), their total indices, and $S_T - S_1$.])

*Each metric's leading factor.* The factor with the largest $S_T$ per condition and metric, with 95% intervals, beside its first-order share at the nominal design; the local picture holds where the share lies in $S_1$'s interval and $S_T - S_1 < 0.05$:

#csv-table("global_metrics", size: 6.6pt, left: (1, 3, 7))

#fig("global_metrics_9", [The metrics at condition 9: $S_1$ (filled), $S_T$ (outline), 95% intervals, and the first-order share (◆); groups in purple.])

*φ#sub[2] at a few times.* $Sigma S_1$ over the single parameters, the factor with the largest $S_T$, and the strongest interaction:

#csv-table("global_phi2", size: 7pt, left: (3, 7))
]

// ---------------------------------------------------------------- frequency response
#if has-frequency [
= Frequency response: bandwidth and its tolerances

A servo's data sheet quotes its frequency response first. It is measured here the way a rig does, on the nonlinear model: a sine at each frequency, the transient discarded until what is left of it changes the fundamental by less than 10#super[−4], the settled period projected on the fundamental. The bandwidth is the lower of the −3 dB and the −90° frequency. Its derivatives with respect to every parameter follow from the sensitivities by the implicit-function theorem at the crossing (checked against re-simulation in the tests); the tolerances are propagated by them (first order) and by Monte Carlo over the review's draws. Beside the measurement, the model linearized at its operating point.

#for row in csv(tables + "/frequency_findings.csv").slice(1) [- #row.at(0)
]

#coloured-table("frequency_verdicts", size: 7.5pt, coloured: (7,), left: (0, 4, 7, 8))

#fig("bode", [Gain and phase of the nonlinear model (dots), the linearized model (dashed) and the first-order band of ± 3σ of the review's tolerances; the −3 dB and −90° frequencies marked.])

#fig("bandwidth_tornado", [What moves the bandwidth: the first-order change for +σ (vermillion) and −σ (blue) of each tolerance, with its share of the bandwidth's variance.])
]

// ---------------------------------------------------------------- summary
= Design-review summary

*Most sensitive parameters per load* (90° step, index $I_E = integral_0^T |lambda_1 delta alpha| d t$ for a 10% change, eq. 23), and the first-order change of the 90% rise time if each parameter is 10% higher than nominal:

#csv-table("summary_sensitive", size: 8pt, left: (0, 2))

K#sub[d], K#sub[axv] and K#sub[p] (the valve's flow gain, its current gain, the controller gain) enter the model only as a product, so their indices are equal for every parameter set. What the results of this file say:

#for row in csv(tables + "/findings.csv").slice(1) [- #row.at(0)
]

*Where first order is not enough.* Each verified parameter was changed by ±10% and ±20% under all nine conditions and the model re-simulated. The table gives the worst integrated error of each prediction, $integral |delta phi_2 - "prediction"| d t$, in percent of $integral |delta phi_2| d t$. Above about 10%, use the second-order prediction (or re-simulate).

#csv-table("summary_first_order_limits", size: 7.5pt)

// ---------------------------------------------------------------- model
= Model and parameters

The closed loop is the sixth-order state model of eq. (19): shaft angle and speed, valve spool position and speed, and the two chamber pressures, with a P controller on the shaft angle. Table 1 lists the 23 parameters α#sub[1]…α#sub[23]#if not is-paper [, with their deviation from the paper's nominal values]; the auxiliary values are those the paper leaves unstated (MODEL.md).

#csv-table("parameters", size: 7pt, left: (0, 1, 2, 3, 4))

#csv-table("auxiliary", size: 7pt, left: (0, 1, 2))

*Operating conditions* (Table 2): steps of 45°, 90° and 135° against 0, 100 and 200 N·m.

#csv-table("conditions", size: 7.5pt)

// ---------------------------------------------------------------- responses
= Step responses

#fig("fig10a_step_responses", [Step responses of the nine conditions; the dot marks the 90% rise time (Fig. 10a).])

#csv-table("step_metrics", size: 7.5pt)

#fig("fig10b_rise_times", [Rise time per condition (Fig. 10b).], width: 85%)

// ---------------------------------------------------------------- first order
= First-order sensitivities

The sensitivity functions $lambda_i = partial x \/ partial alpha_i$ solve $dot(lambda)_i = (partial f \/ partial x) lambda_i + partial f \/ partial alpha_i$, $lambda_i (0) = 0$ (eqs. 20-21), with the Jacobians from dual numbers; $delta x = lambda_i delta alpha_i$ (eq. 22).

#fig("fig07_sensitivity_functions_0Nm", [Sensitivity functions $lambda_1 = partial phi_2 \/ partial alpha_i$ at no load (Fig. 7).])

#fig("fig08_delta_phi2", [$delta phi_2$ for a 10% change of each parameter under the nine conditions (Fig. 8).])

// ---------------------------------------------------------------- index
= Sensitivity index and rankings

$I_E$ of every parameter and condition, with its rank in parentheses (eq. 23):

#csv-table("indices_wide", size: 6pt)

#fig("fig15_index_0Nm", [$I_E$ at no load (Fig. 15).], width: 92%)
#fig("fig16_index_100Nm", [$I_E$ at 100 N·m (Fig. 16).], width: 92%)
#fig("fig17_index_200Nm", [$I_E$ at 200 N·m (Fig. 17).], width: 92%)
#fig("fig18_index_summary", [$I_E$ under the nine conditions (Fig. 18).])

*Ratios* $I_E (K_d) \/ I_E (alpha_i)$ in the form of eqs. (25), (27), (29)#if is-paper [, beside the paper's values] else [ (the paper's values apply to its own parameters only)]:

#csv-table("ratios", size: 7.5pt, left: (0, 1, 2))

// ---------------------------------------------------------------- verification
= Verification by re-simulation

As in section 4.2 of the paper, each verified parameter is changed and the model re-simulated; the difference is compared with the first-order prediction (Figs. 12-14), and with the second-order one (section 7).

#fig("fig12_verification_0Nm", [Re-simulated $delta phi_2$ against first order, +10%, no load (Fig. 12).])
#fig("fig13_verification_100Nm", [The same at 100 N·m (Fig. 13).])
#fig("fig14_verification_200Nm", [The same at 200 N·m (Fig. 14).])

// ---------------------------------------------------------------- second order
= Second order

$mu_(i j) = partial^2 x \/ partial alpha_i partial alpha_j$ for all 276 pairs, from central differences of the dual-number first-order sensitivities (the pointwise second-order equations are ill-posed where a port pressure drop crosses zero). The interaction index is $I_(i j) = integral |mu_(1,i j) delta alpha_i delta alpha_j| d t$.

#csv-table("interactions", size: 7.5pt, left: (0, 1))

Parameters that enter the model through one quantity share a Hessian column. Columns of different groups give two independent estimates of each $mu_(i j)$; where they disagree by more than 3e-4 of $max |mu|$, the response is not twice differentiable on the scale of the difference step (a port pressure drop grazing zero), and that condition's second-order results are not to be trusted.

#csv-table("hessian_check", size: 7.5pt, left: (4,))

#fig("so_interactions_8", [Interaction indices, 90° against 200 N·m.], width: 85%)

#fig("so_verification_9", [Re-simulation against first- and second-order predictions at ±20%, condition 9.])

#fig("so_errors", [Integrated errors of both predictions, every condition and check.], width: 80%)

#csv-table("verification", size: 6.5pt, left: (0, 1, 2))
