//! Model → Cayley-form right-hand side (Table 2): momenta, generalized forces and the state derivative on the expression DAG.
