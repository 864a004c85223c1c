# The claims table, in report order (gptd3/claims.py reads it; claims.md.j2 words each row). Per claim: its id; the
# paper's value as the paper gives it; the metric it is compared with (a dotted path into the run's metrics); the
# numbers behind our reading (`values`: a function of claims.VALUES, or metric paths by name); its criterion (a
# name in claims.CRITERIA); `t`: the paper's numbers, our thresholds and what the claim is about (paper, metric and
# requires may use {name} of t); `shared`: the macro prefixes of claims.md.j2 it shares with other claims;
# `requires`: a metric path that must exist for it to be reported; `true_plant_only`: nothing of it runs on the
# kinematic plant.
- {id: gp_mse, paper: "v 0.00168, ω 0.00197 (units not stated)", metric: gp.mse_v, values: gp, criterion: below the noise, t: {max_ratio: 1.0}}
- {id: td3_1_origin, paper: "{paper_steps} steps", metric: "stage1.td3_1.{start}.gp.settling_step_median", values: td3_1, criterion: settles within, t: {start: origin, paper_steps: 350, max_steps: 700}, shared: [settling, td3_1]}
- {id: pid_origin, paper: "{paper_steps} steps (TD3_1 {min_reduction_pct} % fewer)", metric: stage1.pid.origin.gp.settling_step_median, values: pid_origin, criterion: faster than PID, t: {paper_steps: 1500, max_steps: 3000, min_reduction_pct: 75}, shared: [deterministic]}
- {id: td3_1_untrained, paper: "{paper_steps} steps", metric: "stage1.td3_1.{start}.gp.settling_step_median", values: td3_1, criterion: settles within, t: {start: untrained, paper_steps: 750, max_steps: 1000}, shared: [settling, td3_1]}
- {id: pid_untrained, paper: fails, metric: stage1.pid.untrained.gp.settling_step_median, values: {pid: stage1.pid.untrained.gp.settling_step_median}, criterion: never settles, shared: [deterministic]}
- {id: kanayama, paper: not in the paper, metric: stage1.kanayama.origin.gp.settling_step_median, values: {origin: stage1.kanayama.origin.gp.settling_step_median, untrained: stage1.kanayama.untrained.gp.settling_step_median}, criterion: not judged, shared: [deterministic]}
- {id: gptd3_reward, paper: "+20.93", metric: stage2.improvement.gp.total_reward_delta_median, values: gptd3, criterion: CI above 0, shared: [paired]}
- {id: gptd3_k960, paper: "+{min_gain_pct} %", metric: stage2.improvement.gp.reward_k960_gain_pct_median, values: gptd3, criterion: gain at least, t: {min_gain_pct: 7}, shared: [paired]}
- {id: joint_training, paper: "do not converge (Fig. 5); GPTD3 does", metric: stage2.td3.gp.final_e_d, values: joint, criterion: only GPTD3 converges}
- {id: reward_literal, paper: "yes (it is the paper's reward)", metric: evaluate.stage1_ablations.td3_1_literal.origin.gp.settled_fraction, values: literal, criterion: literal settles, requires: evaluate.stage1_ablations.td3_1_literal}
- {id: td3_1_plant, paper: not tested, metric: "stage1.{family}.origin.plant.settled_fraction", values: plant, criterion: settles often, t: {family: td3_1, min_fraction: 0.8}, shared: [plant], requires: "stage1.{family}"}
- {id: mppi_plant, paper: not tested, metric: "stage1.{family}.origin.plant.settled_fraction", values: plant, criterion: settles often, t: {family: mppi, min_fraction: 0.8}, shared: [plant], requires: "stage1.{family}"}
- {id: adapt_motor, paper: not tested, metric: "adapt.controllers.{change}", values: adapt, criterion: recovered, t: {change: motor_one_0.7}, requires: "adapt.controllers.{change}", true_plant_only: true}
- {id: gptd3_plant, paper: not tested, metric: stage2.improvement.plant.e_c_reduction_pct_median, values: {median: stage2.improvement.plant.e_c_reduction_pct_median, ci95: stage2.improvement.plant.e_c_reduction_pct_ci95, reward_delta: stage2.improvement.plant.total_reward_delta_median}, criterion: CI above 0, requires: stage2.improvement.plant}
