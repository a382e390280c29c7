# expect: receive from nobody
graph: {preset: none, edges: [[agent1, agent2]], leader_edges: [agent1]}
