# expect: graph names unknown agents
graph: {preset: none, edges: [[agent1, robot]], leader_edges: [agent1]}
