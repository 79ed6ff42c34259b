! A lattice's life cycle from Fortran: a 6 x 6 x 6 block of PMMA (spacing 1 mm) held at its
! x = 0 face and pulled at 0.1 m/s along x at the other, stepped explicitly, then saved to a
! checkpoint file and loaded back.
! Checks: the pulled face moved by v t exactly; the energy balance (kinetic + elastic = the
! work of the prescribed faces, undamped) within 1 % of the work; the loaded lattice has the
! same displacements bit for bit. Prints the figures, then "lattice_pull: OK"; exits 1 on any
! failure.
program lattice_pull
  use, intrinsic :: iso_c_binding
  use dlsm
  implicit none
  real(c_double), parameter :: SPACING = 1e-3_c_double, SPEED = 0.1_c_double
  integer(c_int64_t), parameter :: STEPS = 400
  type(c_ptr) :: lat, back
  integer(c_size_t), allocatable :: held(:), pulled(:)
  real(c_double), allocatable :: u(:), u_back(:)
  real(c_double) :: dt_crit, dt, t, kinetic, elastic, work, damping, moved
  integer(c_size_t) :: n, needed
  integer(c_int32_t) :: st, axis
  logical :: ok
  character(len=*), parameter :: PATH = 'lattice_pull.dlsm'

  ok = .true.
  lat = c_null_ptr
  call check(dlsm_lattice_new_box(6_c_size_t, 6_c_size_t, 6_c_size_t, SPACING, lat), 'new_box')
  call check(dlsm_lattice_set_material(lat, 3.09e9_c_double, 0.35_c_double, 1180.0_c_double, &
                                       DLSM_ALPHA_MODEL), 'set_material')
  call check(dlsm_lattice_critical_dt(lat, dt_crit), 'critical_dt')
  dt = 0.5_c_double * dt_crit
  call check(dlsm_lattice_set_dt(lat, dt), 'set_dt')

  call face(0_c_int32_t, held)
  call face(1_c_int32_t, pulled)
  do axis = DLSM_AXIS_X, DLSM_AXIS_Z
    call check(dlsm_lattice_prescribe(lat, held, size(held, kind=c_size_t), axis, DLSM_BC_VALUE, &
                                      0.0_c_double), 'prescribe held')
  end do
  call check(dlsm_lattice_prescribe(lat, pulled, size(pulled, kind=c_size_t), DLSM_AXIS_X, &
                                    DLSM_BC_VELOCITY, SPEED), 'prescribe pulled')
  call check(dlsm_lattice_step(lat, STEPS), 'step')

  call check(dlsm_lattice_num_particles(lat, n), 'num_particles')
  allocate (u(3 * n), u_back(3 * n))
  call check(dlsm_lattice_displacements(lat, u, 3 * n, needed), 'displacements')
  call check(dlsm_lattice_time(lat, t), 'time')
  moved = u(3 * pulled(1) + 1)  ! x of the first pulled particle (C indices are 0-based)
  call check(dlsm_lattice_energies(lat, kinetic, elastic, work, damping), 'energies')
  print '(a, i0, a, es12.5, a, es12.5, a, es12.5)', 'particles = ', n, ' time_s = ', t, &
      ' moved_m = ', moved, ' v_t_m = ', SPEED * t
  print '(a, es12.5, a, es12.5, a, es12.5)', 'kinetic_J = ', kinetic, ' elastic_J = ', elastic, &
      ' work_J = ', work
  ok = ok .and. abs(moved - SPEED * t) <= 1e-12_c_double * SPEED * t
  ok = ok .and. work > 0 .and. abs(kinetic + elastic - work) <= 1e-2_c_double * work

  call check(dlsm_lattice_save(lat, PATH//c_null_char), 'save')
  back = c_null_ptr
  call check(dlsm_lattice_load(PATH//c_null_char, back), 'load')
  call check(dlsm_lattice_displacements(back, u_back, 3 * n, needed), 'displacements (loaded)')
  ok = ok .and. all(transfer(u, 0_c_int64_t, size(u)) == transfer(u_back, 0_c_int64_t, size(u)))
  call dlsm_lattice_free(back)
  call dlsm_lattice_free(lat)
  open (unit=10, file=PATH, status='old')
  close (10, status='delete')

  if (.not. ok) then
    print '(a)', 'lattice_pull: FAILED'
    error stop 1
  end if
  print '(a)', 'lattice_pull: OK'

contains

  subroutine check(status, what)
    integer(c_int32_t), intent(in) :: status
    character(len=*), intent(in) :: what
    if (status /= DLSM_STATUS_OK) then
      print '(a, ": ", a, ": ", a)', what, dlsm_status_name(status), dlsm_error_message()
      error stop 1
    end if
  end subroutine check

  ! The particles of the x face, lower (upper = 0) or upper (1): the two-call pattern.
  subroutine face(upper, particles)
    integer(c_int32_t), intent(in) :: upper
    integer(c_size_t), allocatable, intent(out) :: particles(:)
    integer(c_size_t) :: count, capacity
    count = 0
    allocate (particles(1))
    st = dlsm_lattice_select_face(lat, DLSM_AXIS_X, upper, particles, 0_c_size_t, count)
    if (st /= DLSM_STATUS_BUFFER_TOO_SMALL) call check(st, 'select_face (size)')
    deallocate (particles)
    capacity = count
    allocate (particles(capacity))
    call check(dlsm_lattice_select_face(lat, DLSM_AXIS_X, upper, particles, capacity, count), &
               'select_face')
  end subroutine face

end program lattice_pull
