defaults: [train_eval_schema, _self_]
interval_frames: 50000
episodes: 100
scenarios: [spawn_ahead, catch_up]
final_episodes: 500
final_scenarios: [catch_up, spawn_ahead, full_trajectory]
final_controllers: [rl, proportional, pursuit]
