! The rate-dependent cohesive law at integration points, called the way an Abaqus UMAT is:
! the material constants come in a PROPS array, the law's history in a STATEV array of doubles
! that the host stores per integration point, and the routine returns the force and the tangent
! for the opening at the end of the increment.
!
! Two drives, both pulling virgin points at constant opening rates until they break:
!  1. one call per integration point (umat_point), one point at 1 m/s;
!  2. one batched call (dlsm_law_eval_batch) over four points at 0.5, 1, 2 and 4 m/s, checked bit
!     for bit against umat_point called point by point on the same increments.
! Physics checks against the law's own queries: the highest force reached equals
! dlsm_law_rate_values' peak force at that rate, and the work of the force over the opening
! (trapezoidal sum) equals dlsm_law_work_to_break at that rate, both within 0.1 %.
! Prints one line per drive and point, then "umat_cohesive: OK"; exits 1 on any failure.
module umat_cohesive_law
  use, intrinsic :: iso_c_binding
  use dlsm
  implicit none
  private
  public :: NPROPS, NSTATV, umat_point, law_from_props, state_to_statev, state_from_statev, fail

  ! PROPS: 1 law kind (a DLSM_LAW_* value), 2 k_n (N/m), 3 u* (m), 4 delta1, 5 delta2,
  ! 6 k_red (N/m), 7 udot_ref^u (m/s), 8 udot_ref^k (m/s), 9 eta, 10 xi, 11 rate window (s).
  integer, parameter :: NPROPS = 11
  ! STATEV: 1 u_prev (m), 2 u_max (m), 3 f_max (N), 4 rate (m/s), 5 broken (0/1),
  ! 6 past peak (0/1): the fields of dlsm_bond_state; all zero for a virgin point at rest.
  integer, parameter :: NSTATV = 6

  ! The law is immutable: made once from PROPS and shared by every integration point and
  ! thread, as a UMAT keeps its material data between calls.
  type(c_ptr), save :: law = c_null_ptr

contains

  subroutine fail(what, status)
    character(len=*), intent(in) :: what
    integer(c_int32_t), intent(in) :: status
    print '(a, ": ", a, ": ", a)', what, dlsm_status_name(status), dlsm_error_message()
    error stop 1
  end subroutine fail

  ! The law of PROPS, made on the first call (dlsm_law_new checks every constant).
  function law_from_props(props) result(handle)
    real(c_double), intent(in) :: props(NPROPS)
    type(c_ptr) :: handle
    type(dlsm_rate_params) :: rate
    integer(c_int32_t) :: st
    if (.not. c_associated(law)) then
      rate = dlsm_rate_params(props(7), props(8), props(9), props(10), props(11))
      st = dlsm_law_new(int(props(1), c_int32_t), props(2), props(3), props(4), props(5), &
                        props(6), rate, law)
      if (st /= DLSM_STATUS_OK) call fail('dlsm_law_new', st)
    end if
    handle = law
  end function law_from_props

  subroutine state_from_statev(statev, s)
    real(c_double), intent(in) :: statev(NSTATV)
    type(dlsm_bond_state), intent(out) :: s
    s = dlsm_bond_state(statev(1), statev(2), statev(3), statev(4), &
                        nint(statev(5), c_int32_t), nint(statev(6), c_int32_t))
  end subroutine state_from_statev

  subroutine state_to_statev(s, statev)
    type(dlsm_bond_state), intent(in) :: s
    real(c_double), intent(out) :: statev(NSTATV)
    statev = [s%u_prev, s%u_max, s%f_max, s%rate, real(s%broken, c_double), &
              real(s%past_peak, c_double)]
  end subroutine state_to_statev

  ! One integration point: opening u (m) at the end of an increment of dtime (s); returns the
  ! force (N) and the tangent (N/m) and updates STATEV.
  subroutine umat_point(props, statev, u, dtime, force, ddsdde)
    real(c_double), intent(in) :: props(NPROPS), u, dtime
    real(c_double), intent(inout) :: statev(NSTATV)
    real(c_double), intent(out) :: force, ddsdde
    type(dlsm_bond_state) :: old, new
    integer(c_int32_t) :: st, broke_now
    call state_from_statev(statev, old)
    broke_now = 0
    st = dlsm_law_eval(law_from_props(props), old, u, dtime, force, tangent=ddsdde, &
                       new_state=new, broke_now=broke_now)
    if (st /= DLSM_STATUS_OK) call fail('dlsm_law_eval', st)
    call state_to_statev(new, statev)
  end subroutine umat_point

end module umat_cohesive_law

program umat_cohesive
  use, intrinsic :: iso_c_binding
  use dlsm
  use umat_cohesive_law
  implicit none
  ! PMMA's RD-F law for a bond of k_n = 2.204e5 N/m (dlsm_law_new_from_material with E = 3.09 GPa,
  ! sigma_max = 75 MPa, G_f = 300 N/m, l* = 0.1 mm, delta2 = 0.536 gives these, rounded), and
  ! the paper's Eq. 15 constants; no rate filter.
  real(c_double), parameter :: props(NPROPS) = [real(DLSM_LAW_RDF, c_double), 2.204e5_c_double, &
      6.7885e-6_c_double, 0.3575_c_double, 0.536_c_double, 1.47e5_c_double, 40.0_c_double, &
      5.0_c_double, 4.0_c_double, 0.2_c_double, 0.0_c_double]
  integer, parameter :: NPT = 4
  real(c_double), parameter :: rates(NPT) = [0.5_c_double, 1.0_c_double, 2.0_c_double, 4.0_c_double]
  real(c_double), parameter :: TOL = 1e-3_c_double
  logical :: ok

  ok = .true.
  if (dlsm_abi_version() < 1) error stop 'no ABI version'
  call one_point(1.0_c_double, ok)
  call batched(ok)
  call dlsm_law_free(law_from_props(props))
  if (.not. ok) then
    print '(a)', 'umat_cohesive: FAILED'
    error stop 1
  end if
  print '(a)', 'umat_cohesive: OK'

contains

  ! The law's own peak force and work to break at `rate`, and the increment that resolves its
  ! opening to break in about `increments` steps.
  subroutine expected(rate, increments, peak, work, dt)
    real(c_double), intent(in) :: rate
    integer, intent(in) :: increments
    real(c_double), intent(out) :: peak, work, dt
    real(c_double) :: u_hat
    integer(c_int32_t) :: st
    st = dlsm_law_rate_values(law_from_props(props), rate, u_ult_hat=u_hat, peak_force=peak)
    if (st /= DLSM_STATUS_OK) call fail('dlsm_law_rate_values', st)
    st = dlsm_law_work_to_break(law_from_props(props), rate, work)
    if (st /= DLSM_STATUS_OK) call fail('dlsm_law_work_to_break', st)
    dt = u_hat / (rate * increments)
  end subroutine expected

  subroutine report(label, rate, peak, peak_law, work, work_law, steps, ok)
    character(len=*), intent(in) :: label
    real(c_double), intent(in) :: rate, peak, peak_law, work, work_law
    integer, intent(in) :: steps
    logical, intent(inout) :: ok
    logical :: good
    good = abs(peak / peak_law - 1) < TOL .and. abs(work / work_law - 1) < TOL
    print '(a, " rate_m_s = ", f5.2, " peak_N = ", es12.5, " law_peak_N = ", es12.5, &
          & " work_J = ", es12.5, " law_work_J = ", es12.5, " increments = ", i0, 1x, a)', &
          label, rate, peak, peak_law, work, work_law, steps, merge('ok', 'NO', good)
    ok = ok .and. good
  end subroutine report

  ! Drive 1: one integration point, one call per increment.
  subroutine one_point(rate, ok)
    real(c_double), intent(in) :: rate
    logical, intent(inout) :: ok
    real(c_double) :: statev(NSTATV), peak_law, work_law, dt, u, f, f_old, k, peak, work
    integer :: n
    call expected(rate, 20000, peak_law, work_law, dt)
    statev = 0
    f_old = 0
    peak = 0
    work = 0
    n = 0
    do while (nint(statev(5)) == 0 .and. n < 100000)
      n = n + 1
      u = rate * dt * n
      call umat_point(props, statev, u, dt, f, k)
      work = work + 0.5_c_double * (f + f_old) * rate * dt
      peak = max(peak, f)
      f_old = f
    end do
    call report('point', rate, peak, peak_law, work, work_law, n, ok)
  end subroutine one_point

  ! Drive 2: NPT points in one batched call per increment, each checked against umat_point.
  subroutine batched(ok)
    logical, intent(inout) :: ok
    type(dlsm_bond_state) :: old(NPT), new(NPT)
    real(c_double) :: u(NPT), f(NPT), k(NPT), f_old(NPT), peak(NPT), work(NPT)
    real(c_double) :: peak_law(NPT), work_law(NPT), dts(NPT), dt, statev(NSTATV, NPT), f1, k1
    integer(c_int32_t) :: st
    integer :: n, p, steps(NPT)
    logical :: same
    do p = 1, NPT
      call expected(rates(p), 5000, peak_law(p), work_law(p), dts(p))
    end do
    dt = minval(dts)  ! the fastest point gets about 5000 increments, the slowest more
    statev = 0
    f_old = 0
    peak = 0
    work = 0
    steps = 0
    same = .true.
    n = 0
    do while (any(old%broken == 0) .and. n < 200000)
      n = n + 1
      u = rates * dt * n
      st = dlsm_law_eval_batch(law_from_props(props), int(NPT, c_size_t), old, u, dt, new, f, &
                               tangent=k)
      if (st /= DLSM_STATUS_OK) call fail('dlsm_law_eval_batch', st)
      do p = 1, NPT
        if (old(p)%broken /= 0) cycle
        call umat_point(props, statev(:, p), u(p), dt, f1, k1)
        same = same .and. bits(f1) == bits(f(p)) .and. bits(k1) == bits(k(p)) &
               .and. bits(statev(1, p)) == bits(new(p)%u_prev) &
               .and. bits(statev(2, p)) == bits(new(p)%u_max) &
               .and. bits(statev(3, p)) == bits(new(p)%f_max) &
               .and. bits(statev(4, p)) == bits(new(p)%rate) .and. nint(statev(5, p)) == new(p)%broken
        work(p) = work(p) + 0.5_c_double * (f(p) + f_old(p)) * rates(p) * dt
        peak(p) = max(peak(p), f(p))
        f_old(p) = f(p)
        steps(p) = n
      end do
      old = new
    end do
    do p = 1, NPT
      call report('batch', rates(p), peak(p), peak_law(p), work(p), work_law(p), steps(p), ok)
    end do
    print '(a, l1)', 'batch equals one call per point, bit for bit: ', same
    ok = ok .and. same
  end subroutine batched

  ! The bits of a double, to compare results exactly.
  elemental function bits(x) result(b)
    real(c_double), intent(in) :: x
    integer(c_int64_t) :: b
    b = transfer(x, b)
  end function bits

end program umat_cohesive
