! dlsm: Fortran bindings (module dlsm) to the C ABI of libdlsm, version 2.
!
! Every procedure below is an interface to the C function of the same name in include/dlsm.h,
! where its units, checks and cost are documented; tests/fortran.rs checks every interface
! against the header (name, number of arguments, their types and whether they are passed by
! value) and every constant against the header's value, so they cannot drift apart.
!
! Conventions (those of the C ABI 2):
! - every function returns a status, integer(c_int32_t), DLSM_STATUS_OK (0) on success; on
!   failure dlsm_error_message() returns the thread's message;
! - handles (dlsm_lattice*, dlsm_law*) are type(c_ptr), created by *_new* and released by
!   *_free; a NULL handle is c_null_ptr;
! - booleans are integer(c_int32_t), 0 or 1; particle and bond indices, counts and lengths are
!   integer(c_size_t) and 0-based (the C library's numbering); step counts integer(c_int64_t);
! - law parameters come in the order delta1, delta2 (then kred);
! - variable-length outputs follow the two-call pattern (buf, capacity, needed), lengths in
!   elements (doubles, not vectors; vectors interleaved x1, y1, z1, x2, ...);
! - strings passed in (file paths) end with c_null_char: "out.dlsm"//c_null_char;
! - output arguments marked optional may be left out (the C function receives NULL).
! Fortran forbids passing one array as two arguments that are written (aliasing), so a batch
! evaluation takes distinct arrays for the old and the new law state.
!
! Build: compile this file with the host (gfortran -c dlsm.f90) and link libdlsm
! (docs/install.md).
module dlsm
  use, intrinsic :: iso_c_binding
  implicit none

  ! Enumerations and statuses (the header's values; C int32_t).
  ! The ABI (DLSM_ABI_VERSION of dlsm.h) this module was written for: compare with
  ! dlsm_abi_version() at run time.
  integer(c_int32_t), parameter :: DLSM_MODULE_ABI_VERSION = 2
  ! dlsm_alpha_convention
  integer(c_int32_t), parameter :: DLSM_ALPHA_MODEL = 0
  integer(c_int32_t), parameter :: DLSM_ALPHA_BULK = 1
  ! dlsm_axis
  integer(c_int32_t), parameter :: DLSM_AXIS_X = 0
  integer(c_int32_t), parameter :: DLSM_AXIS_Y = 1
  integer(c_int32_t), parameter :: DLSM_AXIS_Z = 2
  ! dlsm_bc_kind
  integer(c_int32_t), parameter :: DLSM_BC_FREE = 0
  integer(c_int32_t), parameter :: DLSM_BC_VALUE = 1
  integer(c_int32_t), parameter :: DLSM_BC_VELOCITY = 2
  ! dlsm_damaged_shear
  integer(c_int32_t), parameter :: DLSM_DAMAGED_SHEAR_SAME = 0
  integer(c_int32_t), parameter :: DLSM_DAMAGED_SHEAR_SQUARED = 1
  integer(c_int32_t), parameter :: DLSM_DAMAGED_SHEAR_OFF = 2
  ! dlsm_failure_reason
  integer(c_int32_t), parameter :: DLSM_FAILURE_NONE = 0
  integer(c_int32_t), parameter :: DLSM_FAILURE_NON_FINITE = 1
  integer(c_int32_t), parameter :: DLSM_FAILURE_DISPLACEMENT_JUMP = 2
  ! dlsm_fit_update
  integer(c_int32_t), parameter :: DLSM_FIT_UPDATE_REFIT = 0
  integer(c_int32_t), parameter :: DLSM_FIT_UPDATE_FREEZE = 1
  integer(c_int32_t), parameter :: DLSM_FIT_UPDATE_FREEZE_MIDSTEP = 2
  ! Tangent returned by dlsm_law_eval_point / _eval_traction (dlsm_tangent).
  integer(c_int32_t), parameter :: DLSM_TANGENT_ELASTIC = 0
  integer(c_int32_t), parameter :: DLSM_TANGENT_SECANT = 1
  integer(c_int32_t), parameter :: DLSM_TANGENT_CONSISTENT = 2
  ! Phase of the law after an evaluation (dlsm_law_phase).
  integer(c_int32_t), parameter :: DLSM_LAW_PHASE_COMPRESSION = 0
  integer(c_int32_t), parameter :: DLSM_LAW_PHASE_LINEAR = 1
  integer(c_int32_t), parameter :: DLSM_LAW_PHASE_HARDENING = 2
  integer(c_int32_t), parameter :: DLSM_LAW_PHASE_SOFTENING = 3
  integer(c_int32_t), parameter :: DLSM_LAW_PHASE_UNLOADING = 4
  integer(c_int32_t), parameter :: DLSM_LAW_PHASE_BROKEN = 5
  ! Warning bits of dlsm_law_point_result%flags (dlsm_law_point_flag).
  integer(c_int32_t), parameter :: DLSM_LAW_POINT_RATE_JUMP = 1
  integer(c_int32_t), parameter :: DLSM_LAW_POINT_PHASES_CROSSED = 2
  ! dlsm_fit_weight
  integer(c_int32_t), parameter :: DLSM_FIT_WEIGHT_BINARY = 0
  integer(c_int32_t), parameter :: DLSM_FIT_WEIGHT_FADE = 1
  integer(c_int32_t), parameter :: DLSM_FIT_WEIGHT_ULTIMATE = 2
  ! dlsm_law_kind
  integer(c_int32_t), parameter :: DLSM_LAW_ELASTIC = 0
  integer(c_int32_t), parameter :: DLSM_LAW_RI = 1
  integer(c_int32_t), parameter :: DLSM_LAW_RDP = 2
  integer(c_int32_t), parameter :: DLSM_LAW_RDF = 3
  ! dlsm_law_variable
  integer(c_int32_t), parameter :: DLSM_LAW_VARIABLE_NORMAL = 0
  integer(c_int32_t), parameter :: DLSM_LAW_VARIABLE_NORM = 1
  integer(c_int32_t), parameter :: DLSM_LAW_VARIABLE_TENSILE_NORM = 2
  ! dlsm_pmma_breakable
  integer(c_int32_t), parameter :: DLSM_PMMA_BREAKABLE_PAPER = 0
  integer(c_int32_t), parameter :: DLSM_PMMA_BREAKABLE_PLANE = 1
  integer(c_int32_t), parameter :: DLSM_PMMA_BREAKABLE_ALL = 2
  ! dlsm_pmma_precrack
  integer(c_int32_t), parameter :: DLSM_PMMA_PRECRACK_STATIC = 0
  integer(c_int32_t), parameter :: DLSM_PMMA_PRECRACK_DYNAMIC = 1
  ! dlsm_pmma_rate_window
  integer(c_int32_t), parameter :: DLSM_PMMA_RATE_WINDOW_SHEAR_CROSSING = 0
  integer(c_int32_t), parameter :: DLSM_PMMA_RATE_WINDOW_INSTANTANEOUS = 1
  integer(c_int32_t), parameter :: DLSM_PMMA_RATE_WINDOW_SECONDS = 2
  ! dlsm_pmma_springs
  integer(c_int32_t), parameter :: DLSM_PMMA_SPRINGS_EQ2 = 0
  integer(c_int32_t), parameter :: DLSM_PMMA_SPRINGS_PLATE = 1
  ! dlsm_pmma_status
  integer(c_int32_t), parameter :: DLSM_PMMA_STATUS_OK = 0
  integer(c_int32_t), parameter :: DLSM_PMMA_STATUS_UNSTABLE = 1
  integer(c_int32_t), parameter :: DLSM_PMMA_STATUS_RUNAWAY = 2
  integer(c_int32_t), parameter :: DLSM_PMMA_STATUS_TIMEOUT = 3
  integer(c_int32_t), parameter :: DLSM_PMMA_STATUS_SHORT = 4
  ! dlsm_shear_model
  integer(c_int32_t), parameter :: DLSM_SHEAR_MULTIBODY = 0
  integer(c_int32_t), parameter :: DLSM_SHEAR_MULTIBODY_LITERAL = 1
  integer(c_int32_t), parameter :: DLSM_SHEAR_TWOBODY = 2
  ! dlsm_status
  integer(c_int32_t), parameter :: DLSM_STATUS_OK = 0
  integer(c_int32_t), parameter :: DLSM_STATUS_NULL_ARGUMENT = 1
  integer(c_int32_t), parameter :: DLSM_STATUS_INVALID_ARGUMENT = 2
  integer(c_int32_t), parameter :: DLSM_STATUS_BUFFER_TOO_SMALL = 3
  integer(c_int32_t), parameter :: DLSM_STATUS_INVALID_STATE = 4
  integer(c_int32_t), parameter :: DLSM_STATUS_NUMERICAL = 5
  integer(c_int32_t), parameter :: DLSM_STATUS_INTERNAL = 6
  integer(c_int32_t), parameter :: DLSM_STATUS_OUT_OF_MEMORY = 7
  integer(c_int32_t), parameter :: DLSM_STATUS_UNSUPPORTED = 8

  ! Eq. 15 parameters of a rate-dependent law (dlsm_rate_params). window: time constant of the
  ! rate filter (s), 0 = the instantaneous backward difference.
  type, bind(C) :: dlsm_rate_params
    real(c_double) :: udot_ref_u = 0.0_c_double
    real(c_double) :: udot_ref_k = 0.0_c_double
    real(c_double) :: eta = 0.0_c_double
    real(c_double) :: xi = 0.0_c_double
    real(c_double) :: window = 0.0_c_double
  end type dlsm_rate_params

  ! Result of dlsm_law_eval_point; set struct_size = c_sizeof(result) before the call.
  type, bind(C) :: dlsm_law_point_result
    integer(c_size_t) :: struct_size = 0
    real(c_double) :: force = 0.0_c_double
    real(c_double) :: tangent = 0.0_c_double
    real(c_double) :: secant = 0.0_c_double
    real(c_double) :: rate = 0.0_c_double
    real(c_double) :: dt_ratio = 0.0_c_double
    real(c_double) :: rate_jump = 0.0_c_double
    integer(c_size_t) :: phases_crossed = 0
    integer(c_int32_t) :: phase = 0
    integer(c_int32_t) :: flags = 0
    integer(c_int32_t) :: broke_now = 0
  end type dlsm_law_point_result

  ! Result of dlsm_law_eval_traction (traction N, tangent N/m row-major 3x3); set struct_size.
  type, bind(C) :: dlsm_law_traction_result
    integer(c_size_t) :: struct_size = 0
    real(c_double) :: traction(3) = 0.0_c_double
    real(c_double) :: tangent(9) = 0.0_c_double
    real(c_double) :: opening = 0.0_c_double
    real(c_double) :: force = 0.0_c_double
    real(c_double) :: rate = 0.0_c_double
    real(c_double) :: dt_ratio = 0.0_c_double
    real(c_double) :: rate_jump = 0.0_c_double
    integer(c_size_t) :: phases_crossed = 0
    integer(c_int32_t) :: phase = 0
    integer(c_int32_t) :: flags = 0
    integer(c_int32_t) :: broke_now = 0
  end type dlsm_law_traction_result

  ! One broken bond (dlsm_broken_bond): its particles i < j (0-based), the time it broke (s)
  ! and the midpoint of its reference positions (m).
  type, bind(C) :: dlsm_broken_bond
    integer(c_size_t) :: i
    integer(c_size_t) :: j
    real(c_double) :: time
    real(c_double) :: midpoint(3)
  end type dlsm_broken_bond

  ! The history of one bond or integration point (dlsm_bond_state); a virgin bond at rest is
  ! all zero (dlsm_law_state_init).
  type, bind(C) :: dlsm_bond_state
    real(c_double) :: u_prev = 0.0_c_double
    real(c_double) :: u_max = 0.0_c_double
    real(c_double) :: f_max = 0.0_c_double
    real(c_double) :: rate = 0.0_c_double
    integer(c_int32_t) :: broken = 0
    integer(c_int32_t) :: past_peak = 0
  end type dlsm_bond_state

  interface
    ! Save the complete state of `lat` to the file `path` (a NUL-terminated path): geometry ...
    function dlsm_lattice_save(lat, path) bind(C, name="dlsm_lattice_save") result(r)
      import :: c_char, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      character(kind=c_char), intent(in) :: path(*)
      integer(c_int32_t) :: r
    end function dlsm_lattice_save

    ! Make a new lattice from the checkpoint file `path` (written by `dlsm_lattice_save` or ...
    function dlsm_lattice_load(path, out) bind(C, name="dlsm_lattice_load") result(r)
      import :: c_char, c_int32_t, c_ptr
      character(kind=c_char), intent(in) :: path(*)
      type(c_ptr), intent(out) :: out
      integer(c_int32_t) :: r
    end function dlsm_lattice_load

    ! Write the checkpoint of `lat` (the bytes `dlsm_lattice_save` writes to a file) into ...
    function dlsm_lattice_save_to_buffer(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_save_to_buffer") result(r)
      import :: c_int32_t, c_int8_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_int8_t), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_save_to_buffer

    ! Make a new lattice from the checkpoint in `buf[len]` (bytes, as written by ...
    function dlsm_lattice_load_from_buffer(buf, len, out) bind(C, &
        name="dlsm_lattice_load_from_buffer") result(r)
      import :: c_int32_t, c_int8_t, c_ptr, c_size_t
      integer(c_int8_t), intent(in) :: buf(*)
      integer(c_size_t), value :: len
      type(c_ptr), intent(out) :: out
      integer(c_int32_t) :: r
    end function dlsm_lattice_load_from_buffer

    ! Runtime library version as major*10000 + minor*100 + patch.
    function dlsm_version() bind(C, name="dlsm_version") result(r)
      import :: c_int32_t
      integer(c_int32_t) :: r
    end function dlsm_version

    ! Runtime ABI version; equal to `DLSM_ABI_VERSION` when header and library match.
    function dlsm_abi_version() bind(C, name="dlsm_abi_version") result(r)
      import :: c_int32_t
      integer(c_int32_t) :: r
    end function dlsm_abi_version

    ! A static, NUL-terminated name for a status code (any int32_t value is accepted) (never ...
    function dlsm_status_str(status) bind(C, name="dlsm_status_str") result(r)
      import :: c_int32_t, c_ptr
      integer(c_int32_t), value :: status
      type(c_ptr) :: r
    end function dlsm_status_str

    ! Copy the calling thread's last error message (empty after a successful call) into `buf`.
    function dlsm_last_error_message(buf, capacity, needed) bind(C, &
        name="dlsm_last_error_message") result(r)
      import :: c_char, c_int32_t, c_size_t
      character(kind=c_char), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_last_error_message

    ! Give the lattice a cohesive law for its breakable bonds.
    function dlsm_lattice_set_law(lat, law) bind(C, name="dlsm_lattice_set_law") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      type(c_ptr), value :: law
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_law

    ! Create a law from material properties (Eqs.
    function dlsm_lattice_new_law(lat, kind, sigma_max, gf, delta1, delta2, rate, out) bind(C, &
        name="dlsm_lattice_new_law") result(r)
      import :: c_double, c_int32_t, c_ptr, dlsm_rate_params
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: kind
      real(c_double), value :: sigma_max
      real(c_double), value :: gf
      real(c_double), value :: delta1
      real(c_double), value :: delta2
      type(dlsm_rate_params), intent(in), optional :: rate
      type(c_ptr), intent(out) :: out
      integer(c_int32_t) :: r
    end function dlsm_lattice_new_law

    ! Choose what the law reads as a bond's deformation (`variable`: a `dlsm_law_variable`; ...
    function dlsm_lattice_set_law_variable(lat, variable) bind(C, &
        name="dlsm_lattice_set_law_variable") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: variable
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_law_variable

    ! Choose how a damaged bond's weight in the strain fit follows its damage (`weight`: a ...
    function dlsm_lattice_set_fit_weight(lat, weight) bind(C, &
        name="dlsm_lattice_set_fit_weight") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: weight
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_fit_weight

    ! Choose how a damaged bond's shear spring follows its damage when k_s < 0 (`mode`: a ...
    function dlsm_lattice_set_damaged_shear(lat, mode) bind(C, &
        name="dlsm_lattice_set_damaged_shear") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: mode
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_damaged_shear

    ! Pay back the energy the law bonds create (`on`: 1) or not (0, the default).
    function dlsm_lattice_set_energy_payback(lat, on) bind(C, &
        name="dlsm_lattice_set_energy_payback") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: on
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_energy_payback

    ! Choose what the strain fit does with the weight a bond loses (`update`: a `dlsm_fit_update`).
    function dlsm_lattice_set_fit_update(lat, update) bind(C, &
        name="dlsm_lattice_set_fit_update") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: update
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_fit_update

    ! Switch fracture on (`on` = 1) or off (`on` = 0; other values are refused).
    function dlsm_lattice_set_fracture(lat, on) bind(C, &
        name="dlsm_lattice_set_fracture") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: on
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_fracture

    ! Make every bond breakable (the default of a new lattice).
    function dlsm_lattice_set_breakable_all(lat) bind(C, &
        name="dlsm_lattice_set_breakable_all") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_breakable_all

    ! Make breakable only the bonds that cross the plane x[`axis`] = `value` (`axis`: a ...
    function dlsm_lattice_set_breakable_plane(lat, axis, value) bind(C, &
        name="dlsm_lattice_set_breakable_plane") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: axis
      real(c_double), value :: value
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_breakable_plane

    ! Make breakable only the bonds whose reference midpoint lies in the box [lo, hi] (m, ...
    function dlsm_lattice_set_breakable_box(lat, lo, hi) bind(C, &
        name="dlsm_lattice_set_breakable_box") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(in) :: lo(3)
      real(c_double), intent(in) :: hi(3)
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_breakable_box

    ! Cut a pre-crack: every intact bond that crosses the plane x[`axis`] = `value` (`axis`: ...
    function dlsm_lattice_cut_rectangle(lat, axis, value, lo, hi, n_cut) bind(C, &
        name="dlsm_lattice_cut_rectangle") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: axis
      real(c_double), value :: value
      real(c_double), intent(in) :: lo(3)
      real(c_double), intent(in) :: hi(3)
      integer(c_size_t), intent(out) :: n_cut
      integer(c_int32_t) :: r
    end function dlsm_lattice_cut_rectangle

    ! Cut a crack into a loaded lattice (the rectangle and its checks as in ...
    function dlsm_lattice_cut_rectangle_loaded(lat, axis, value, lo, hi, n_cut, &
        energy) bind(C, name="dlsm_lattice_cut_rectangle_loaded") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: axis
      real(c_double), value :: value
      real(c_double), intent(in) :: lo(3)
      real(c_double), intent(in) :: hi(3)
      integer(c_size_t), intent(out) :: n_cut
      real(c_double), intent(out) :: energy
      integer(c_int32_t) :: r
    end function dlsm_lattice_cut_rectangle_loaded

    ! The number of bonds broken by the law so far (`n` required); pre-crack cuts are not counted.
    function dlsm_lattice_num_broken(lat, n) bind(C, name="dlsm_lattice_num_broken") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(out) :: n
      integer(c_int32_t) :: r
    end function dlsm_lattice_num_broken

    ! The number of bonds cut by pre-cracks (`dlsm_lattice_cut_rectangle`) so far (`n` required).
    function dlsm_lattice_num_cut(lat, n) bind(C, name="dlsm_lattice_num_cut") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(out) :: n
      integer(c_int32_t) :: r
    end function dlsm_lattice_num_cut

    ! Read the bonds broken by the law, in the order they broke, from record `first` (0-based) on;
    ! two-call pattern: `needed` receives num_broken - first.
    function dlsm_lattice_broken_bonds(lat, first, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_broken_bonds") result(r)
      import :: c_int32_t, c_ptr, c_size_t, dlsm_broken_bond
      type(c_ptr), value :: lat
      integer(c_size_t), value :: first
      type(dlsm_broken_bond), intent(inout) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_broken_bonds

    ! Per-bond broken flags (0/1, one per bond) into `buf[capacity]`, two-call pattern.
    function dlsm_lattice_broken_mask(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_broken_mask") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_int32_t), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_broken_mask

    ! Per-bond breakable flags (0/1, one per bond) into `buf[capacity]`, two-call pattern.
    function dlsm_lattice_breakable_mask(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_breakable_mask") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_int32_t), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_breakable_mask

    ! Per-particle damage (dimensionless, in [0, 1]) into `buf[capacity]`: ...
    function dlsm_lattice_damage(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_damage") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_damage

    ! The energy account (J) at the last completed integer time level, t - dt (t itself ...
    function dlsm_lattice_energy_audit(lat, kinetic, elastic, dissipated, external_work, &
        damping_work) bind(C, name="dlsm_lattice_energy_audit") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: kinetic
      real(c_double), intent(out) :: elastic
      real(c_double), intent(out) :: dissipated
      real(c_double), intent(out) :: external_work
      real(c_double), intent(out) :: damping_work
      integer(c_int32_t) :: r
    end function dlsm_lattice_energy_audit

    ! Energy the law bonds created since the lattice was built (J, >= 0) into `*created` ...
    function dlsm_lattice_energy_created(lat, created) bind(C, &
        name="dlsm_lattice_energy_created") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: created
      integer(c_int32_t) :: r
    end function dlsm_lattice_energy_created

    ! What the energy payback (`dlsm_lattice_set_energy_payback`) has removed so far into ...
    function dlsm_lattice_energy_payback(lat, paid, owed, unpaid) bind(C, &
        name="dlsm_lattice_energy_payback") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: paid
      real(c_double), intent(out) :: owed
      real(c_double), intent(out) :: unpaid
      integer(c_int32_t) :: r
    end function dlsm_lattice_energy_payback

    ! Create a simple-cubic box of `nx` x `ny` x `nz` particles (each >= 1) at spacing ...
    function dlsm_lattice_new_box(nx, ny, nz, spacing, out) bind(C, &
        name="dlsm_lattice_new_box") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      integer(c_size_t), value :: nx
      integer(c_size_t), value :: ny
      integer(c_size_t), value :: nz
      real(c_double), value :: spacing
      type(c_ptr), intent(out) :: out
      integer(c_int32_t) :: r
    end function dlsm_lattice_new_box

    ! Create a lattice from `n_points` (>= 1) host-given particle positions `xyz[3 n_points]` ...
    function dlsm_lattice_new_from_points(xyz, n_points, spacing, radius, out) bind(C, &
        name="dlsm_lattice_new_from_points") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      real(c_double), intent(in) :: xyz(*)
      integer(c_size_t), value :: n_points
      real(c_double), value :: spacing
      real(c_double), value :: radius
      type(c_ptr), intent(out) :: out
      integer(c_int32_t) :: r
    end function dlsm_lattice_new_from_points

    ! Release a lattice.
    subroutine dlsm_lattice_free(lat) bind(C, name="dlsm_lattice_free")
      import :: c_ptr
      type(c_ptr), value :: lat
    end subroutine dlsm_lattice_free

    ! Set the material: Young's modulus `e` (Pa, > 0), Poisson ratio `nu` (in (-1, 0.5)), ...
    function dlsm_lattice_set_material(lat, e, nu, rho, alpha_convention) bind(C, &
        name="dlsm_lattice_set_material") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), value :: e
      real(c_double), value :: nu
      real(c_double), value :: rho
      integer(c_int32_t), value :: alpha_convention
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_material

    ! The material: `e` (Pa), `nu` (-), `rho` (kg/m^3), `alpha_convention`.
    function dlsm_lattice_get_material(lat, e, nu, rho, alpha_convention) bind(C, &
        name="dlsm_lattice_get_material") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: e
      real(c_double), intent(out) :: nu
      real(c_double), intent(out) :: rho
      integer(c_int32_t), intent(out) :: alpha_convention
      integer(c_int32_t) :: r
    end function dlsm_lattice_get_material

    ! The DLSM micro-parameters derived from the material (Eq.
    function dlsm_lattice_micro_params(lat, kn, ks, alpha, mass) bind(C, &
        name="dlsm_lattice_micro_params") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: kn
      real(c_double), intent(out) :: ks
      real(c_double), intent(out) :: alpha
      real(c_double), intent(out) :: mass
      integer(c_int32_t) :: r
    end function dlsm_lattice_micro_params

    ! Override the spring stiffnesses Eq.
    function dlsm_lattice_set_stiffness(lat, kn, ks) bind(C, &
        name="dlsm_lattice_set_stiffness") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), value :: kn
      real(c_double), value :: ks
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_stiffness

    ! Choose the shear spring (`shear_model`: a `dlsm_shear_model`).
    function dlsm_lattice_set_shear_model(lat, shear_model) bind(C, &
        name="dlsm_lattice_set_shear_model") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: shear_model
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_shear_model

    ! The shear spring in use (`shear_model` required).
    function dlsm_lattice_get_shear_model(lat, shear_model) bind(C, &
        name="dlsm_lattice_get_shear_model") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), intent(out) :: shear_model
      integer(c_int32_t) :: r
    end function dlsm_lattice_get_shear_model

    ! The critical time step of the explicit integration (s; `dt` required): 2 / omega_max ...
    function dlsm_lattice_critical_dt(lat, dt) bind(C, name="dlsm_lattice_critical_dt") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: dt
      integer(c_int32_t) :: r
    end function dlsm_lattice_critical_dt

    ! Set the time step `dt` (s, finite, > 0, not subnormal, at most ...
    function dlsm_lattice_set_dt(lat, dt) bind(C, name="dlsm_lattice_set_dt") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), value :: dt
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_dt

    ! The time step in use (s; `dt` required).
    function dlsm_lattice_get_dt(lat, dt) bind(C, name="dlsm_lattice_get_dt") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: dt
      integer(c_int32_t) :: r
    end function dlsm_lattice_get_dt

    ! Set the damping of the free DOFs (both 0 by default: undamped, energy-conserving).
    function dlsm_lattice_set_damping(lat, mass_proportional, local) bind(C, &
        name="dlsm_lattice_set_damping") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), value :: mass_proportional
      real(c_double), value :: local
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_damping

    ! Size of the lattice's own thread pool: `threads` >= 1, or 0 for one thread per core.
    function dlsm_lattice_set_threads(lat, threads) bind(C, &
        name="dlsm_lattice_set_threads") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), value :: threads
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_threads

    ! The number of threads of the lattice's pool (`threads` required; 0 was resolved to the ...
    function dlsm_lattice_get_threads(lat, threads) bind(C, &
        name="dlsm_lattice_get_threads") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(out) :: threads
      integer(c_int32_t) :: r
    end function dlsm_lattice_get_threads

    ! Prescribe (or free) the DOF `axis` (a `dlsm_axis`) of each of the `n` particles ...
    function dlsm_lattice_prescribe(lat, particles, n, axis, kind, value) bind(C, &
        name="dlsm_lattice_prescribe") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(in) :: particles(*)
      integer(c_size_t), value :: n
      integer(c_int32_t), value :: axis
      integer(c_int32_t), value :: kind
      real(c_double), value :: value
      integer(c_int32_t) :: r
    end function dlsm_lattice_prescribe

    ! Select the particles of a box face: those whose coordinate on `axis` (a `dlsm_axis`) ...
    function dlsm_lattice_select_face(lat, axis, upper, particles, capacity, count) bind(C, &
        name="dlsm_lattice_select_face") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_int32_t), value :: axis
      integer(c_int32_t), value :: upper
      integer(c_size_t), intent(out) :: particles(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: count
      integer(c_int32_t) :: r
    end function dlsm_lattice_select_face

    ! Select the particles whose reference position lies in the axis-aligned box [lo, hi] (m, ...
    function dlsm_lattice_select_box(lat, lo, hi, particles, capacity, count) bind(C, &
        name="dlsm_lattice_select_box") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(in) :: lo(3)
      real(c_double), intent(in) :: hi(3)
      integer(c_size_t), intent(out) :: particles(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: count
      integer(c_int32_t) :: r
    end function dlsm_lattice_select_box

    ! Set the external force on each of the `n` particles `particles[n]` to `forces[3 n]` (N, ...
    function dlsm_lattice_set_external_forces(lat, particles, n, forces) bind(C, &
        name="dlsm_lattice_set_external_forces") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(in) :: particles(*)
      integer(c_size_t), value :: n
      real(c_double), intent(in) :: forces(*)
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_external_forces

    ! Replace every displacement with `u[3 n]` (m, finite, interleaved); `n` must equal ...
    function dlsm_lattice_set_displacements(lat, u, n) bind(C, &
        name="dlsm_lattice_set_displacements") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(in) :: u(*)
      integer(c_size_t), value :: n
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_displacements

    ! Replace every velocity with `v[3 n]` (m/s, finite, interleaved); `n` must equal ...
    function dlsm_lattice_set_velocities(lat, v, n) bind(C, &
        name="dlsm_lattice_set_velocities") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(in) :: v(*)
      integer(c_size_t), value :: n
      integer(c_int32_t) :: r
    end function dlsm_lattice_set_velocities

    ! Static equilibrium of the linear-elastic lattice under the current prescriptions and ...
    function dlsm_lattice_static_solve(lat, tol, max_iter, iterations, residual) bind(C, &
        name="dlsm_lattice_static_solve") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), value :: tol
      integer(c_size_t), value :: max_iter
      integer(c_size_t), intent(out), optional :: iterations
      real(c_double), intent(out), optional :: residual
      integer(c_int32_t) :: r
    end function dlsm_lattice_static_solve

    ! Advance `n_steps` explicit central-difference steps of `dlsm_lattice_get_dt` each.
    function dlsm_lattice_step(lat, n_steps) bind(C, name="dlsm_lattice_step") result(r)
      import :: c_int32_t, c_int64_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int64_t), value :: n_steps
      integer(c_int32_t) :: r
    end function dlsm_lattice_step

    ! The failed step of the last `dlsm_lattice_step` call: `*reason` (required) its ...
    function dlsm_lattice_last_failure(lat, reason, step, time) bind(C, &
        name="dlsm_lattice_last_failure") result(r)
      import :: c_double, c_int32_t, c_int64_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int32_t), intent(out) :: reason
      integer(c_int64_t), intent(out) :: step
      real(c_double), intent(out) :: time
      integer(c_int32_t) :: r
    end function dlsm_lattice_last_failure

    ! The number of particles N (`n` required).
    function dlsm_lattice_num_particles(lat, n) bind(C, &
        name="dlsm_lattice_num_particles") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(out) :: n
      integer(c_int32_t) :: r
    end function dlsm_lattice_num_particles

    ! The number of bonds (`n` required).
    function dlsm_lattice_num_bonds(lat, n) bind(C, name="dlsm_lattice_num_bonds") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(out) :: n
      integer(c_int32_t) :: r
    end function dlsm_lattice_num_bonds

    ! The particle spacing d (m; `spacing` required).
    function dlsm_lattice_spacing(lat, spacing) bind(C, name="dlsm_lattice_spacing") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: spacing
      integer(c_int32_t) :: r
    end function dlsm_lattice_spacing

    ! The bonds' particle pairs into `ij[capacity]`, interleaved i0,j0,i1,j1,.
    function dlsm_lattice_bonds(lat, ij, capacity, needed) bind(C, &
        name="dlsm_lattice_bonds") result(r)
      import :: c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      integer(c_size_t), intent(out) :: ij(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_bonds

    ! Reference positions (m) into `buf[capacity]`, interleaved x0,y0,z0,...: 3N doubles are ...
    function dlsm_lattice_positions(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_positions") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_positions

    ! Displacements at the current time (m) into `buf[capacity]`, interleaved: 3N doubles ...
    function dlsm_lattice_displacements(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_displacements") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_displacements

    ! Velocities (m/s) of the last half step (t - dt/2, the leapfrog velocity) into ...
    function dlsm_lattice_velocities(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_velocities") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_velocities

    ! Internal (bond) force on each particle (N) at the current displacements into ...
    function dlsm_lattice_internal_forces(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_internal_forces") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_internal_forces

    ! Least-squares particle strains (dimensionless) of the current displacements into ...
    function dlsm_lattice_strains(lat, buf, capacity, needed) bind(C, &
        name="dlsm_lattice_strains") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: buf(*)
      integer(c_size_t), value :: capacity
      integer(c_size_t), intent(out) :: needed
      integer(c_int32_t) :: r
    end function dlsm_lattice_strains

    ! Energies (J) at the last completed integer time level, t - dt (t itself before the ...
    function dlsm_lattice_energies(lat, kinetic, elastic, external_work, damping_work) bind(C, &
        name="dlsm_lattice_energies") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: kinetic
      real(c_double), intent(out) :: elastic
      real(c_double), intent(out) :: external_work
      real(c_double), intent(out) :: damping_work
      integer(c_int32_t) :: r
    end function dlsm_lattice_energies

    ! The simulated time t (s; `t` required): steps taken x their time steps.
    function dlsm_lattice_time(lat, t) bind(C, name="dlsm_lattice_time") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: lat
      real(c_double), intent(out) :: t
      integer(c_int32_t) :: r
    end function dlsm_lattice_time

    ! The number of steps taken since creation (`n` required).
    function dlsm_lattice_steps(lat, n) bind(C, name="dlsm_lattice_steps") result(r)
      import :: c_int32_t, c_int64_t, c_ptr
      type(c_ptr), value :: lat
      integer(c_int64_t), intent(out) :: n
      integer(c_int32_t) :: r
    end function dlsm_lattice_steps

    ! Create a law from its own parameters.
    function dlsm_law_new(kind, kn, u_ult, delta1, delta2, kred, rate, out) bind(C, &
        name="dlsm_law_new") result(r)
      import :: c_double, c_int32_t, c_ptr, dlsm_rate_params
      integer(c_int32_t), value :: kind
      real(c_double), value :: kn
      real(c_double), value :: u_ult
      real(c_double), value :: delta1
      real(c_double), value :: delta2
      real(c_double), value :: kred
      type(dlsm_rate_params), intent(in), optional :: rate
      type(c_ptr), intent(out) :: out
      integer(c_int32_t) :: r
    end function dlsm_law_new

    ! Create a law from material properties by Eqs.
    function dlsm_law_new_from_material(kind, kn, e, sigma_max, gf, l_star, delta1, delta2, &
        rate, out) bind(C, name="dlsm_law_new_from_material") result(r)
      import :: c_double, c_int32_t, c_ptr, dlsm_rate_params
      integer(c_int32_t), value :: kind
      real(c_double), value :: kn
      real(c_double), value :: e
      real(c_double), value :: sigma_max
      real(c_double), value :: gf
      real(c_double), value :: l_star
      real(c_double), value :: delta1
      real(c_double), value :: delta2
      type(dlsm_rate_params), intent(in), optional :: rate
      type(c_ptr), intent(out) :: out
      integer(c_int32_t) :: r
    end function dlsm_law_new_from_material

    ! Release a law.
    subroutine dlsm_law_free(law) bind(C, name="dlsm_law_free")
      import :: c_ptr
      type(c_ptr), value :: law
    end subroutine dlsm_law_free

    ! The law's kind (`kind` required).
    function dlsm_law_get_kind(law, kind) bind(C, name="dlsm_law_get_kind") result(r)
      import :: c_int32_t, c_ptr
      type(c_ptr), value :: law
      integer(c_int32_t), intent(out) :: kind
      integer(c_int32_t) :: r
    end function dlsm_law_get_kind

    ! The law's static parameters.
    function dlsm_law_params(law, u_ult, delta1, delta2, kred, kn, alpha_eq13, &
        peak_force_static) bind(C, name="dlsm_law_params") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: law
      real(c_double), intent(out), optional :: u_ult
      real(c_double), intent(out), optional :: delta1
      real(c_double), intent(out), optional :: delta2
      real(c_double), intent(out), optional :: kred
      real(c_double), intent(out), optional :: kn
      real(c_double), intent(out), optional :: alpha_eq13
      real(c_double), intent(out), optional :: peak_force_static
      integer(c_int32_t) :: r
    end function dlsm_law_params

    ! Eq.
    function dlsm_law_rate_values(law, rate, u_ult_hat, kred_hat, peak_force) bind(C, &
        name="dlsm_law_rate_values") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: law
      real(c_double), value :: rate
      real(c_double), intent(out), optional :: u_ult_hat
      real(c_double), intent(out), optional :: kred_hat
      real(c_double), intent(out), optional :: peak_force
      integer(c_int32_t) :: r
    end function dlsm_law_rate_values

    ! Work (J) to break a virgin bond pulled at the constant rate `rate` (m/s, finite, at ...
    function dlsm_law_work_to_break(law, rate, work_J) bind(C, &
        name="dlsm_law_work_to_break") result(r)
      import :: c_double, c_int32_t, c_ptr
      type(c_ptr), value :: law
      real(c_double), value :: rate
      real(c_double), intent(out) :: work_J
      integer(c_int32_t) :: r
    end function dlsm_law_work_to_break

    ! Evaluate one bond at the law variable `u` (m, finite, > 0 opening) after a step `dt` ...
    function dlsm_law_eval(law, old, u, dt, force, secant, tangent, new_state, &
        broke_now) bind(C, name="dlsm_law_eval") result(r)
      import :: c_double, c_int32_t, c_ptr, dlsm_bond_state
      type(c_ptr), value :: law
      type(dlsm_bond_state), intent(in) :: old
      real(c_double), value :: u
      real(c_double), value :: dt
      real(c_double), intent(out) :: force
      real(c_double), intent(out), optional :: secant
      real(c_double), intent(out), optional :: tangent
      type(dlsm_bond_state), intent(inout) :: new_state
      integer(c_int32_t), intent(out), optional :: broke_now
      integer(c_int32_t) :: r
    end function dlsm_law_eval

    ! One integration point: force, the tangent of kind `tangent` (DLSM_TANGENT_*), phase and
    ! step warnings with a suggested dt ratio (header: dlsm_law_eval_point).
    function dlsm_law_eval_point(law, old, u, dt, tangent, max_rate_jump, new_state, result) &
        bind(C, name="dlsm_law_eval_point") result(r)
      import :: c_double, c_int32_t, c_ptr, dlsm_bond_state, dlsm_law_point_result
      type(c_ptr), value :: law
      type(dlsm_bond_state), intent(in) :: old
      real(c_double), value :: u
      real(c_double), value :: dt
      integer(c_int32_t), value :: tangent
      real(c_double), value :: max_rate_jump
      type(dlsm_bond_state), intent(inout) :: new_state
      type(dlsm_law_point_result), intent(inout) :: result
      integer(c_int32_t) :: r
    end function dlsm_law_eval_point

    ! A cohesive element: openings (normal, tangential 1, tangential 2) in m, traction vector and
    ! its 3x3 tangent out (header: dlsm_law_eval_traction).
    function dlsm_law_eval_traction(law, old, opening, dt, tangent, max_rate_jump, new_state, &
        result) bind(C, name="dlsm_law_eval_traction") result(r)
      import :: c_double, c_int32_t, c_ptr, dlsm_bond_state, dlsm_law_traction_result
      type(c_ptr), value :: law
      type(dlsm_bond_state), intent(in) :: old
      real(c_double), intent(in) :: opening(3)
      real(c_double), value :: dt
      integer(c_int32_t), value :: tangent
      real(c_double), value :: max_rate_jump
      type(dlsm_bond_state), intent(inout) :: new_state
      type(dlsm_law_traction_result), intent(inout) :: result
      integer(c_int32_t) :: r
    end function dlsm_law_eval_traction

    ! As `dlsm_law_eval`, with the deformation rate `rate` (m/s, finite, at most the law's ...
    function dlsm_law_eval_rate(law, old, u, rate, force, secant, tangent, new_state, &
        broke_now) bind(C, name="dlsm_law_eval_rate") result(r)
      import :: c_double, c_int32_t, c_ptr, dlsm_bond_state
      type(c_ptr), value :: law
      type(dlsm_bond_state), intent(in) :: old
      real(c_double), value :: u
      real(c_double), value :: rate
      real(c_double), intent(out) :: force
      real(c_double), intent(out), optional :: secant
      real(c_double), intent(out), optional :: tangent
      type(dlsm_bond_state), intent(inout) :: new_state
      integer(c_int32_t), intent(out), optional :: broke_now
      integer(c_int32_t) :: r
    end function dlsm_law_eval_rate

    ! Evaluate `n` bonds as `dlsm_law_eval` would one at a time (bit for bit the same ...
    function dlsm_law_eval_batch(law, n, old, u, dt, new_state, force, tangent, broke) bind(C, &
        name="dlsm_law_eval_batch") result(r)
      import :: c_double, c_int32_t, c_ptr, c_size_t, dlsm_bond_state
      type(c_ptr), value :: law
      integer(c_size_t), value :: n
      type(dlsm_bond_state), intent(in) :: old(*)
      real(c_double), intent(in) :: u(*)
      real(c_double), value :: dt
      type(dlsm_bond_state), intent(inout) :: new_state(*)
      real(c_double), intent(out) :: force(*)
      real(c_double), intent(out), optional :: tangent(*)
      integer(c_int32_t), intent(out), optional :: broke(*)
      integer(c_int32_t) :: r
    end function dlsm_law_eval_batch

    ! Reset a bond record to a virgin bond at rest (all fields zero).
    function dlsm_law_state_init(state) bind(C, name="dlsm_law_state_init") result(r)
      import :: c_int32_t, dlsm_bond_state
      type(dlsm_bond_state), intent(inout) :: state
      integer(c_int32_t) :: r
    end function dlsm_law_state_init
  end interface

contains

  ! The calling thread's last error message (empty after a successful call), as a Fortran
  ! string: dlsm_last_error_message's two calls.
  function dlsm_error_message() result(msg)
    character(len=:), allocatable :: msg
    character(kind=c_char), allocatable :: buf(:)
    integer(c_size_t) :: needed, capacity
    integer(c_int32_t) :: st
    integer :: k
    msg = ''
    allocate (buf(1))
    st = dlsm_last_error_message(buf, 0_c_size_t, needed)
    if (st /= DLSM_STATUS_OK .and. st /= DLSM_STATUS_BUFFER_TOO_SMALL) return
    deallocate (buf)
    capacity = max(needed, 1_c_size_t)
    allocate (buf(capacity))
    st = dlsm_last_error_message(buf, capacity, needed)
    if (st /= DLSM_STATUS_OK) return
    do k = 1, int(min(needed, capacity))
      if (buf(k) == c_null_char) exit
      msg = msg//buf(k)
    end do
  end function dlsm_error_message

  ! The name of a status code (dlsm_status_str) as a Fortran string.
  function dlsm_status_name(status) result(name)
    integer(c_int32_t), intent(in) :: status
    character(len=:), allocatable :: name
    character(kind=c_char), pointer :: chars(:)
    integer :: k
    call c_f_pointer(dlsm_status_str(status), chars, [64])
    name = ''
    do k = 1, 64
      if (chars(k) == c_null_char) exit
      name = name//chars(k)
    end do
  end function dlsm_status_name

end module dlsm
