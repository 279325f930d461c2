//! Integrators: fixed-step RK4, MATLAB-compatible `ode45` (Dormand–Prince 5(4)) and DOP853, with dense output and event location.
