# expect: self loop
graph: {preset: none, edges: [[agent1, agent1]], leader_edges: [agent1]}
